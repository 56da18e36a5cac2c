"""The MJX environment convention (MuJoCo Playground's ``MjxEnv`` shape, trainable with brax).

``State(data, obs, reward, done, metrics, info)`` as a flax struct; ``reset(rng)`` and
``step(state, action)`` are pure and jit/vmap friendly; ``observation_size``, ``action_size``,
``dt``, ``mj_model`` and ``mjx_model`` describe the env. Vendored (a few lines) rather than
depending on ``playground``, which pins warp-lang.
"""

from __future__ import annotations

import abc
from typing import Any

import jax
import mujoco
from flax import struct
from mujoco import mjx


@struct.dataclass
class State:
    data: mjx.Data
    obs: jax.Array
    reward: jax.Array
    done: jax.Array
    metrics: dict[str, jax.Array]
    info: dict[str, Any]

    def tree_replace(self, params: dict[str, Any]) -> State:
        """Replace nested fields by dotted path, e.g. ``{"data.qpos": q, "info.steps": 0}``."""
        new = self
        for path, value in params.items():
            new = _replace_path(new, path.split("."), value)
        return new


def _replace_path(obj, keys, value):
    head, *rest = keys
    if isinstance(obj, dict):
        return {**obj, head: value if not rest else _replace_path(obj[head], rest, value)}
    return obj.replace(**{head: value if not rest else _replace_path(getattr(obj, head), rest, value)})


class MjxEnv(abc.ABC):
    """Base class: subclasses implement reset/step and the model properties."""

    @abc.abstractmethod
    def reset(self, rng: jax.Array) -> State: ...

    @abc.abstractmethod
    def step(self, state: State, action: jax.Array) -> State: ...

    @property
    @abc.abstractmethod
    def action_size(self) -> int: ...

    @property
    @abc.abstractmethod
    def mj_model(self) -> mujoco.MjModel: ...

    @property
    @abc.abstractmethod
    def mjx_model(self) -> mjx.Model: ...

    @property
    def dt(self) -> float:
        """Control step in seconds (the config's ``ctrl_dt``)."""
        return self.config.ctrl_dt

    @property
    def episode_steps(self) -> int:
        """Steps before truncation (the config's ``episode_steps``)."""
        return self.config.episode_steps

    @property
    def observation_size(self) -> int:
        obs = jax.eval_shape(self.reset, jax.random.PRNGKey(0)).obs
        return int(obs.shape[-1])

    @property
    def unwrapped(self) -> MjxEnv:
        return self

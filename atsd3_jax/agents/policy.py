"""The trained deterministic policy of a run (``Policy``), whatever trained it."""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp

from atsd3_jax.config import Config


@dataclasses.dataclass
class Policy:
    """A trained deterministic policy: ``policy(obs)`` for obs [O] or [B, O] -> actions.

    With attention, ``pairs`` (from ``sample_pairs(key, batch)``) may be given; by default they are
    drawn from the checkpoint's pool with ``key`` (default: PRNGKey(0)). A stateful policy (the
    reflex controller of a CMA-ES run) has ``init_carry`` and ``step_fn`` instead of ``apply``: use
    ``carry = policy.initial_carry(B)`` at each reset, then ``carry, action = policy.step(carry, obs)``."""

    config: Config
    params: Any  # the learner state of one seed (PPO's (normalizer, policy, value); CMA-ES: reflex parameters)
    apply: Callable[..., jax.Array] | None  # jitted (params, obs [B, O], pairs) -> actions [B, A]
    pool: Any = None
    sampler: Callable[..., Any] | None = None
    init_carry: Callable[..., Any] | None = None  # (params, batch: int) -> the policy's state for B envs
    step_fn: Callable[..., Any] | None = None  # (params, carry, obs [B, O]) -> (carry, actions [B, A])
    # True: acts on the run's bare env (atsd3_jax.agents.controller.whole_controller: the reflex base and the
    # action repeat folded in); False: on the env the run trained in (atsd3_jax.agents.residual.policy_env)
    bare_env: bool = False

    @property
    def stateful(self) -> bool:
        return self.step_fn is not None

    def initial_carry(self, batch_size: int):
        """The policy's own state at an episode start, for ``batch_size`` envs (None if stateless)."""
        return self.init_carry(self.params, batch_size) if self.stateful else None

    def step(self, carry, obs) -> tuple[Any, jax.Array]:
        """One step of a stateful policy: obs [B, O] -> (new carry, actions [B, A])."""
        if not self.stateful:
            return carry, self(obs)
        return _jitted_step(self.step_fn)(self.params, carry, jnp.asarray(obs, jnp.float32))

    def sample_pairs(self, key: jax.Array, batch_size: int):
        return None if self.sampler is None else self.sampler(self.pool, key, batch_size)

    def __call__(self, obs, pairs=None, key: jax.Array | None = None) -> jax.Array:
        if self.stateful:
            raise TypeError("this policy keeps a state between steps: use policy.initial_carry(B) and policy.step")
        obs = jnp.asarray(obs, jnp.float32)
        single = obs.ndim == 1
        batch = obs[None] if single else obs
        if pairs is None and self.sampler is not None:
            pairs = self.sample_pairs(jax.random.PRNGKey(0) if key is None else key, batch.shape[0])
        action = self.apply(self.params, batch, pairs)
        return action[0] if single else action


@functools.cache
def _jitted_step(step_fn):
    return jax.jit(step_fn)

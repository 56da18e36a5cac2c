"""Batched-training wrappers: vmap, episode bookkeeping, auto-reset and a NaN guard.

``wrap_for_training(env)`` gives brax's ``wrap`` / Playground's ``wrap_for_brax_training`` shape:
``reset(keys [B, 2])`` and ``step(states, actions [B, A])`` over a batch. When an env ends
(termination, truncation, or a non-finite / exploding state) it is reset in place with a fresh
draw (new target field), and ``info["last_obs"]`` keeps the observation the episode ended on,
so learners can bootstrap truncated episodes. ``info["truncation"]`` stays distinct from
termination. An unstable env is reset, counted in ``metrics["unstable_resets"]`` and given
reward 0, and never touches the other envs of the batch.

``wrap_for_training(env, pooled_starts=True)`` restarts an ended env from a state drawn beforehand
(``info["next_start"]``, placed with ``with_starts``), as brax's and MuJoCo Playground's auto-reset
restart from a stored first state, rather than from a ``reset`` computed inside every step: the
step's program then holds no ``reset``, which on the leg was almost half of a training chunk's
compile (benchmarks/HISTORY.md section 15). The caller draws the starts anew between programs (the
off-policy trainer before every chunk); an env that ends twice in between restarts from the same
state twice.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from envs.mjx_env import MjxEnv, State

MAX_QVEL = 1e3  # rad/s or m/s: beyond this the state counts as exploded


class Wrapper(MjxEnv):
    def __init__(self, env: MjxEnv):
        self.env = env

    def reset(self, rng):
        return self.env.reset(rng)

    def step(self, state, action):
        return self.env.step(state, action)

    @property
    def action_size(self):
        return self.env.action_size

    @property
    def observation_size(self):
        return self.env.observation_size

    @property
    def mj_model(self):
        return self.env.mj_model

    @property
    def mjx_model(self):
        return self.env.mjx_model

    @property
    def dt(self):
        return self.env.dt

    @property
    def unwrapped(self):
        return self.env.unwrapped

    def __getattr__(self, name):
        if name == "env":
            raise AttributeError(name)
        return getattr(self.env, name)


class AutoResetWrapper(Wrapper):
    """Single-env: episode return/length, NaN guard, and reset on done (vmap it for batches);
    ``pooled_starts``: on done, the state in ``info["next_start"]`` rather than a fresh ``reset``."""

    def __init__(self, env: MjxEnv, pooled_starts: bool = False):
        super().__init__(env)
        self.pooled_starts = pooled_starts

    def reset(self, rng):
        return self.begin(self.env.reset(rng))

    def begin(self, state: State) -> State:
        """This wrapper's state around a fresh state of the inner env (its ``reset``'s)."""
        return self._with_episode_info(state, jnp.zeros(()), jnp.zeros((), jnp.int32))

    @staticmethod
    def _with_episode_info(state: State, ret, length) -> State:
        info = {
            **state.info,
            "episode_return": ret,
            "episode_length": length,
            "last_obs": state.obs,
            "episode_done": jnp.zeros(()),
            "finished_return": jnp.zeros(()),
            "finished_length": jnp.zeros(()),
        }
        metrics = {**state.metrics, "unstable_resets": jnp.zeros(())}
        return state.replace(info=info, metrics=metrics)

    def step(self, state: State, action):
        # the inner env gets its state as it made it: without this wrapper's info and metrics
        inner = state.replace(
            info={k: v for k, v in state.info.items() if k not in _WRAPPER_KEYS},
            metrics={k: v for k, v in state.metrics.items() if k != "unstable_resets"},
        )
        nxt = self.env.step(inner, action)
        unstable = ~is_stable(nxt)
        reward = jnp.where(unstable, 0.0, nxt.reward)
        done = jnp.maximum(nxt.done, unstable.astype(nxt.done.dtype))
        ret = state.info["episode_return"] + reward
        length = state.info["episode_length"] + 1

        if self.pooled_starts:
            if NEXT_START not in state.info:
                raise KeyError(f'a pooled auto-reset steps states with info["{NEXT_START}"]: see with_starts')
            fresh = state.info[NEXT_START]
        else:
            fresh = self.env.reset(nxt.info["rng"])
        # keep the unstable env's garbage out of jnp.where's other branch: zero non-finite leaves
        cleaned = jax.tree.map(_zero_non_finite, nxt)
        out = jax.tree.map(lambda f, n: jnp.where(done > 0, f, n), fresh, cleaned)
        info = {
            **out.info,
            "truncation": jnp.where(unstable, 0.0, nxt.info["truncation"]),
            "episode_return": jnp.where(done > 0, 0.0, ret),
            "episode_length": jnp.where(done > 0, 0, length),
            "last_obs": jnp.where(unstable, state.obs, cleaned.obs),
            "episode_done": done,
            "finished_return": jnp.where(done > 0, ret, 0.0),
            "finished_length": jnp.where(done > 0, length, 0).astype(jnp.float32),
            **({NEXT_START: fresh} if self.pooled_starts else {}),
        }
        metrics = {**cleaned.metrics, "unstable_resets": unstable.astype(jnp.float32)}
        return out.replace(reward=reward, done=done, info=info, metrics=metrics)


def is_stable(state: State) -> jax.Array:
    """Whether an env state (or a batch of them: the last axis reduced) is physical: its
    observation, positions, speeds and reward finite and no speed beyond ``MAX_QVEL`` (an
    exploded integration). The auto-reset ends an episode on an unstable step with reward 0, and
    CMA-ES's rollouts count nothing from it."""
    d = state.data
    finite = (jnp.all(jnp.isfinite(state.obs), axis=-1) & jnp.all(jnp.isfinite(d.qpos), axis=-1)
              & jnp.all(jnp.isfinite(d.qvel), axis=-1) & jnp.isfinite(state.reward))  # fmt: skip
    return finite & (jnp.max(jnp.abs(d.qvel), axis=-1) < MAX_QVEL)


def _zero_non_finite(x):
    return jnp.where(jnp.isfinite(x), x, 0) if jnp.issubdtype(x.dtype, jnp.floating) else x


_EPISODE_KEYS = ("episode_return", "episode_length", "last_obs", "episode_done", "finished_return", "finished_length")
NEXT_START = "next_start"  # a pooled auto-reset's restart state
_WRAPPER_KEYS = (*_EPISODE_KEYS, NEXT_START)


def with_starts(states: State, starts: State) -> State:
    """``states`` (a pooled auto-reset's) with ``starts`` (the inner env's fresh states, one per env)
    as where each env restarts when it ends."""
    return states.replace(info={**states.info, NEXT_START: starts})


def without_starts(states: State) -> State:
    """``states`` less their restart states (what a trainer carries between its programs)."""
    return states.replace(info={k: v for k, v in states.info.items() if k != NEXT_START})


class ActionRepeatWrapper(Wrapper):
    """Frame skip: each action is held for ``repeat`` control steps of the env (the L2M2019
    winners used 4). Rewards add up (each ``reward/<term>`` metric too); the step ends early,
    holding its state, once the env is done; ``dt`` and ``episode_steps`` are those of the
    repeated step."""

    def __init__(self, env: MjxEnv, repeat: int):
        super().__init__(env)
        if repeat < 1:
            raise ValueError(f"action repeat must be >= 1, got {repeat}")
        self.repeat = int(repeat)

    @property
    def dt(self):
        return self.env.dt * self.repeat

    @property
    def episode_steps(self) -> int:
        return -(-self.env.episode_steps // self.repeat)

    def step(self, state: State, action):
        def one(carry, _):
            state, reward, terms, done = carry
            nxt = self.env.step(state, action)
            live = done == 0
            reward = reward + jnp.where(live, nxt.reward, 0.0)
            terms = {k: v + jnp.where(live, nxt.metrics[k], 0.0) for k, v in terms.items()}
            nxt = jax.tree.map(lambda new, old: jnp.where(live, new, old), nxt, state)
            return (nxt, reward, terms, jnp.maximum(done, nxt.done)), None

        terms = {k: jnp.zeros_like(v) for k, v in state.metrics.items() if k.startswith("reward/")}
        init = (state, jnp.zeros_like(state.reward), terms, jnp.zeros_like(state.done))
        (nxt, reward, terms, done), _ = jax.lax.scan(one, init, None, length=self.repeat)
        return nxt.replace(reward=reward, done=done, metrics={**nxt.metrics, **terms})


class VmapWrapper(Wrapper):
    """Batch over the leading axis: ``reset(keys [B, 2])``, ``step(states, actions [B, A])``."""

    def reset(self, rng):
        return jax.vmap(self.env.reset)(rng)

    def step(self, state, action):
        return jax.vmap(self.env.step)(state, action)


def wrap_for_training(env: MjxEnv, pooled_starts: bool = False) -> VmapWrapper:
    """Auto-reset with a NaN guard per env, then vmap over the batch (``pooled_starts``: see the
    module's docstring)."""
    return VmapWrapper(AutoResetWrapper(env, pooled_starts))

"""A pure-JAX ring replay buffer (flashbax's call shape: ``init`` / ``add`` / ``sample(state, key)``).

All state lives in ``ReplayBufferState`` (no Python-side counters), so the functions jit, scan
and vmap (over seeds) freely. Observations are stored in a compact float dtype (float16 by
default: ~3 significant digits, range +/-65504, enough for L2M2019's observation, whose values
stay within +/-50), which halves the memory of the 339-dim obs and next obs: Table 2's 5e6
transitions (obs 339, action 22) take 7.26 GB instead of 14.04 GB in float32.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct


class Transition(NamedTuple):
    obs: Any
    action: Any
    reward: Any
    discount: Any  # 0 at termination, 1 otherwise (truncation still bootstraps)
    next_obs: Any
    # the expert's action at obs (agent.bc_labels: reflex, DAgger's labels): stored only when given,
    # None (no array) otherwise
    expert_action: Any = None


@struct.dataclass
class ReplayBufferState:
    data: Transition  # arrays with leading axis [capacity]
    insert_index: jax.Array  # int32: where the next item goes
    size: jax.Array  # int32: items stored (<= capacity)


OBS_FIELDS = ("obs", "next_obs")


def _storage_dtype(name: str, x, obs_dtype):
    return jnp.dtype(obs_dtype) if name in OBS_FIELDS else jnp.asarray(x).dtype


def init(capacity: int, example: Transition, obs_dtype=jnp.float16) -> ReplayBufferState:
    """An empty buffer for ``capacity`` transitions shaped like ``example`` (one transition)."""
    if capacity < 1:
        raise ValueError(f"replay buffer capacity must be >= 1, got {capacity}")
    data = Transition(
        *(
            None if x is None else jnp.zeros((capacity, *jnp.shape(x)), _storage_dtype(name, x, obs_dtype))
            for name, x in zip(Transition._fields, example, strict=True)
        )
    )
    return ReplayBufferState(data, jnp.zeros((), jnp.int32), jnp.zeros((), jnp.int32))


def memory_bytes(capacity: int, example: Transition, obs_dtype=jnp.float16) -> int:
    """Bytes the buffer's arrays take."""
    return int(
        sum(
            capacity * int(np.prod(jnp.shape(x), dtype=np.int64)) * _storage_dtype(name, x, obs_dtype).itemsize
            for name, x in zip(Transition._fields, example, strict=True)
            if x is not None
        )
    )


def add(state: ReplayBufferState, batch: Transition) -> ReplayBufferState:
    """Insert a batch of transitions (leading axis n <= capacity), overwriting the oldest."""
    capacity = state.data.obs.shape[0]
    n = jnp.shape(batch.obs)[0]
    if n > capacity:
        raise ValueError(f"cannot add {n} transitions to a buffer of capacity {capacity}")
    idx = (state.insert_index + jnp.arange(n, dtype=jnp.int32)) % capacity
    data = jax.tree.map(lambda buf, x: buf.at[idx].set(x.astype(buf.dtype)), state.data, batch)
    return ReplayBufferState(
        data,
        (state.insert_index + n) % capacity,
        jnp.minimum(state.size + n, capacity).astype(jnp.int32),
    )


def sample(state: ReplayBufferState, key: jax.Array, batch_size: int, dtype=jnp.float32) -> Transition:
    """``batch_size`` transitions drawn uniformly (with replacement) from what is stored."""
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(state.size, 1))

    def take(x):
        return jnp.take(x, idx, axis=0).astype(dtype if x.dtype.kind == "f" else x.dtype)

    return jax.tree.map(take, state.data)


def sample_n_step(
    state: ReplayBufferState, key: jax.Array, batch_size: int, n: int, gamma: float, stride: int, dtype=jnp.float32
) -> Transition:
    """``batch_size`` n-step transitions: from a uniformly drawn start, up to n consecutive
    transitions of the same env (``stride`` apart: the env batch size of each insert), cut at an
    episode's end (termination, or a reset: next_obs differs from the following obs) and at the
    newest transition. reward = sum_k gamma^k r_k over the m used, next_obs = the m-th's, discount =
    gamma^(m-1) x its (1 - terminal), so ``r + gamma * discount * V(next_obs)`` is the n-step target."""
    capacity = state.data.obs.shape[0]
    start = jax.random.randint(key, (batch_size,), 0, jnp.maximum(state.size, 1))
    steps = jnp.arange(n)
    ids = (start[:, None] + steps[None, :] * stride) % capacity  # [B, n]
    data = jax.tree.map(lambda x: jnp.take(x, ids, axis=0), state.data)
    newer = (state.insert_index - 1 - start) % capacity  # transitions written after the start
    exists = steps[None, :] * stride <= newer[:, None]  # [B, n]
    same_episode = jnp.all(data.next_obs[:, :-1] == data.obs[:, 1:], axis=-1) & (data.discount[:, :-1] > 0)
    alive = jnp.cumprod(jnp.concatenate([exists[:, :1], exists[:, 1:] & same_episode], axis=1), axis=1)
    used = jnp.sum(alive, axis=1).astype(jnp.int32)  # m >= 1
    last = used - 1
    powers = gamma ** steps.astype(jnp.float32)
    reward = jnp.sum(alive * powers[None, :] * data.reward.astype(jnp.float32), axis=1)
    pick = jnp.arange(batch_size)
    discount = powers[last] * data.discount[pick, last].astype(jnp.float32)
    return Transition(
        data.obs[:, 0].astype(dtype),
        data.action[:, 0],
        reward,
        discount,
        data.next_obs[pick, last].astype(dtype),
        None if data.expert_action is None else data.expert_action[:, 0],
    )


def can_sample(state: ReplayBufferState, batch_size: int) -> jax.Array:
    return state.size >= batch_size

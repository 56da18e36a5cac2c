"""Key-value attention state reconstruction (Li et al. 2023, Sec. 6.2 and Algorithm 1 lines 9-13).

For a state s and n (s_j, u_j) pairs sampled from the replay buffer (the keys and values): scores
q_j = Q(s, u_j) from a critic, weights w = softmax(q / temperature), s' = sum_j w_j s_j and the
reconstructed state s'' = s + s' (element-wise). One batched computation for a minibatch of B
states against n pairs, shared by the whole minibatch ([n, ...]) or drawn per state
([B, n, ...]). The score function is passed in (SPEC.md: critic 1, gradient stopped by default),
so the learner decides which critic scores and on which representation.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

from atsd3_jax.agents.sd3 import replay_buffer as rb

ScoreFn = Callable[[jax.Array, jax.Array], jax.Array]  # (obs [B, O], actions [B, n, A]) -> [B, n]


class Reconstruction(NamedTuple):
    obs: jax.Array  # s'' = s + s', [B, O]
    weights: jax.Array  # attention weights over the pairs, [B, n]


def reconstruct(
    obs: jax.Array,
    pair_obs: jax.Array,
    pair_actions: jax.Array,
    score: ScoreFn,
    temperature: float = 1.0,
    stop_score_gradient: bool = True,
) -> Reconstruction:
    """s'' for each of the B states in ``obs`` [B, O] against pairs [n, O] / [n, A] (shared) or
    [B, n, O] / [B, n, A] (per state). ``score`` gives Q(s, u_j) as [B, n]."""
    b = obs.shape[0]
    shared = pair_obs.ndim == 2
    actions = jnp.broadcast_to(pair_actions, (b, *pair_actions.shape)) if shared else pair_actions
    q = score(obs, actions)
    if stop_score_gradient:
        q = jax.lax.stop_gradient(q)
    weights = jax.nn.softmax(q / temperature, axis=-1)
    values = pair_obs.astype(obs.dtype)
    s_prime = weights @ values if shared else jnp.einsum("bn,bno->bo", weights, values)
    return Reconstruction(obs + s_prime, weights)


def sample_pairs(buffer: rb.ReplayBufferState, key: jax.Array, n: int, batch_size: int | None = None):
    """n (s_j, u_j) pairs from the buffer: [n, ...] shared, or [batch_size, n, ...] per state."""
    shape = (n,) if batch_size is None else (batch_size, n)
    idx = jax.random.randint(key, shape, 0, jnp.maximum(buffer.size, 1))
    return jnp.take(buffer.data.obs, idx, axis=0).astype(jnp.float32), jnp.take(buffer.data.action, idx, axis=0)

"""SD3's softmax value operator (Pan et al. 2020, Eq. 6 of Li et al. 2023), computed in log space."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def softmax_operator(q: jax.Array, beta: float | jax.Array, log_p: jax.Array | None = None) -> jax.Array:
    """softmax_beta(q) = sum_k q_k e^(beta q_k) / sum_k e^(beta q_k) over the last axis.

    q: [..., K] values of K sampled actions; beta >= 0 (0 gives the mean, ``jnp.inf`` the max);
    log_p: optional [..., K] log densities of the sampling noise, for importance sampling (each
    term's weight is divided by p_k). Computed as a softmax of beta q - log p, so it is stable for
    any scale of q. Returns [...].
    """
    q = jnp.asarray(q)
    beta = jnp.asarray(beta, dtype=q.dtype)
    finite_beta = jnp.where(jnp.isinf(beta), 0.0, beta)
    logits = finite_beta * q
    if log_p is not None:
        logits = logits - log_p
    weights = jax.nn.softmax(logits, axis=-1)
    soft = jnp.sum(weights * q, axis=-1)
    return jnp.where(jnp.isinf(beta), jnp.max(q, axis=-1), soft)

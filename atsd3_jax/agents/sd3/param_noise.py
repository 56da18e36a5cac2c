"""Parameter-space noise (Plappert et al. 2017; Li et al. 2023 Sec. 4.4, Table 2).

The acting actor is a perturbed copy: every weight and bias plus N(0, sigma^2), layer-norm
parameters left as they are (Plappert et al.'s recipe, with layer norm in the actor). Every
adaptation period (``adapt``), as Plappert et al. do: a fresh perturbation of the *current*
actor parameters at the current sigma is compared with the current actor on a batch of states,
d = sqrt(mean (pi(s) - pi~(s))^2); sigma /= alpha if d > delta else sigma *= alpha, so sigma
settles where d is about delta; then every env gets a fresh perturbation of the current actors
at the new sigma. Table 2: sigma_0 1.55, delta 0.001, alpha 1.05.

``agent.param_noise_adaptation: proportional`` replaces the fixed factor with delta / d (within
x/ ``PROPORTIONAL_LIMIT``): d is about linear in sigma below saturation
(benchmarks/param_noise_sensitivity.py), so sigma reaches its settling point in a few adaptations.
Plappert's factor needs log(sigma_0 / sigma*) / log(alpha) of them: a trained AT_SD3 actor's sigma*
is about 1e-5, 240 adaptations below Table 2's 1.55 at alpha 1.05.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
from flax import struct

from atsd3_jax.agents.sd3.networks import Params


@struct.dataclass
class ParamNoiseState:
    sigma: jax.Array  # [] the current perturbation scale
    env_actor_params: Params  # [num_envs, num_actors, ...]: each env's perturbed actors
    distance: jax.Array  # [] the last measured action distance


def perturb(params: Params, key: jax.Array, sigma: jax.Array) -> Params:
    """``params`` with N(0, sigma^2) added to every leaf outside LayerNorm modules."""
    flat, treedef = jax.tree_util.tree_flatten_with_path(params)
    keys = jax.random.split(key, len(flat))
    out = []
    for (path, leaf), k in zip(flat, keys, strict=True):
        names = [str(getattr(p, "key", "")) for p in path]
        if any(name.startswith("LayerNorm") for name in names):
            out.append(leaf)
        else:
            out.append(leaf + sigma * jax.random.normal(k, leaf.shape, leaf.dtype))
    return jax.tree_util.tree_unflatten(treedef, out)


def action_distance(clean: jax.Array, perturbed: jax.Array) -> jax.Array:
    """sqrt(mean((pi(s) - pi~(s))^2)) over states and action dimensions."""
    return jnp.sqrt(jnp.mean((clean - perturbed) ** 2))


PROPORTIONAL_LIMIT = 10.0  # the proportional rule's largest factor per adaptation, either way


def adapt_sigma(
    sigma: jax.Array, distance: jax.Array, desired: float = 0.001, coefficient: float = 1.05, proportional: bool = False
):
    """Shrink sigma when the perturbed policy strays further than ``desired``, grow it otherwise:
    by ``coefficient`` (Plappert et al.), or ``proportional``: by desired / distance, within
    x/ ``PROPORTIONAL_LIMIT``."""
    if proportional:
        return sigma * jnp.clip(desired / distance, 1.0 / PROPORTIONAL_LIMIT, PROPORTIONAL_LIMIT)
    return jnp.where(distance > desired, sigma / coefficient, sigma * coefficient)


def redraw(actor_params: Params, key: jax.Array, num_envs: int, sigma: jax.Array) -> Params:
    """A fresh perturbation of the (stacked) actors for each env: [num_envs, members, ...]."""
    return jax.vmap(lambda k: perturb(actor_params, k, sigma))(jax.random.split(key, num_envs))


def init(actor_params: Params, key: jax.Array, num_envs: int, sigma: float) -> ParamNoiseState:
    sigma = jnp.asarray(sigma, jnp.float32)
    return ParamNoiseState(sigma, redraw(actor_params, key, num_envs, sigma), jnp.zeros((), jnp.float32))


def adapt(
    noise: ParamNoiseState,
    actor_params: Params,
    distance_of: Callable[[Params], jax.Array],
    key: jax.Array,
    num_envs: int,
    desired: float,
    coefficient: float,
    proportional: bool = False,
) -> ParamNoiseState:
    """One adaptation: ``distance_of(perturbed actor params)`` for a fresh perturbation of the
    current ``actor_params`` at the current sigma sets the new sigma; the envs' perturbations are
    then redrawn from ``actor_params`` at it."""
    k_measure, k_redraw = jax.random.split(key)
    distance = distance_of(perturb(actor_params, k_measure, noise.sigma))
    sigma = adapt_sigma(noise.sigma, distance, desired, coefficient, proportional)
    return ParamNoiseState(sigma, redraw(actor_params, k_redraw, num_envs, sigma), distance)

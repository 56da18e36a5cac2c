"""Parameter-space noise: perturbations change the acting actor, sigma adapts the right way."""

import jax
import jax.numpy as jnp
import numpy as np

from atsd3_jax.networks import Actor
from atsd3_jax.param_noise import action_distance, adapt_sigma, perturb


def test_sigma_adapts_in_the_right_direction():
    sigma = jnp.asarray(1.55)
    np.testing.assert_allclose(float(adapt_sigma(sigma, jnp.asarray(0.01))), 1.55 / 1.05, rtol=1e-6)  # too far
    np.testing.assert_allclose(float(adapt_sigma(sigma, jnp.asarray(0.0001))), 1.55 * 1.05, rtol=1e-6)  # too close


def test_perturbation_changes_the_acting_actor_and_spares_layer_norm():
    actor = Actor(action_size=22, layer_norm=True)
    obs = jax.random.normal(jax.random.PRNGKey(0), (64, 339))
    params = actor.init(jax.random.PRNGKey(1), obs)
    noisy = perturb(params, jax.random.PRNGKey(2), jnp.asarray(0.05))
    clean_a, noisy_a = actor.apply(params, obs), actor.apply(noisy, obs)
    d = float(action_distance(clean_a, noisy_a))
    assert d > 1e-3  # the acting output really differs (the check the paper's code would fail)
    for (path, a), b in zip(jax.tree_util.tree_flatten_with_path(params)[0], jax.tree.leaves(noisy), strict=True):
        is_ln = any(str(getattr(p, "key", "")).startswith("LayerNorm") for p in path)
        assert np.array_equal(np.asarray(a), np.asarray(b)) == is_ln
    smaller = perturb(params, jax.random.PRNGKey(2), jnp.asarray(0.005))
    assert float(action_distance(clean_a, actor.apply(smaller, obs))) < d  # distance grows with sigma
    again = perturb(params, jax.random.PRNGKey(2), jnp.asarray(0.05))
    assert all(np.array_equal(x, y) for x, y in zip(jax.tree.leaves(again), jax.tree.leaves(noisy), strict=True))

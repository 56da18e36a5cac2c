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


def test_per_env_perturbed_actors_act_differently_from_the_clean_policy():
    from atsd3_jax import param_noise
    from atsd3_jax.config import AgentConfig
    from atsd3_jax.learner import make_learner

    agent = AgentConfig(actor_hidden=(16,), critic_hidden=(16,), actor_layer_norm=True, param_noise=True)
    learner = make_learner(5, 2, agent, 0.0, 1.0)
    state = learner.init(jax.random.PRNGKey(0))
    noise = param_noise.init(state.actor_params, jax.random.PRNGKey(1), 4, 0.3)
    obs = jnp.tile(jax.random.normal(jax.random.PRNGKey(2), (1, 5)), (4, 1))  # 4 envs in the same state
    clean = np.asarray(learner.policy(state, obs))
    noisy = np.asarray(learner.perturbed_policy(state, noise.env_actor_params, obs))
    assert noisy.shape == (4, 2) and not np.allclose(noisy, clean)
    assert len({tuple(np.round(a, 6)) for a in noisy}) == 4  # each env has its own perturbation


def test_sigma_adapts_inside_the_training_loop():
    """From sigma_0 = 1.55 the perturbed actors stray far beyond delta = 0.001, so every adaptation
    (each 50 env steps here) divides sigma by 1.05."""
    from test_train import PENDULUM

    from atsd3_jax.config import make_config
    from atsd3_jax.train import train

    overrides = {
        **PENDULUM, "agent.param_noise": True, "agent.actor_layer_norm": True, "agent.param_noise_interval": 50,
        "train.total_env_steps": 3200, "train.warmup_transitions": 800, "train.eval_envs": 0, "train.num_seeds": 1,
    }  # fmt: skip
    result = train(make_config(overrides), progress=lambda r: None)
    history = result.history  # 2 chunks of 200 steps: adaptations at steps 50, 100, 150, then 200 ... 350
    final_sigma = float(jax.device_get(result.state.noise.sigma)[0])
    assert history[0]["param_noise/distance"] > 0.001
    np.testing.assert_allclose(final_sigma, 1.55 / 1.05**7, rtol=1e-5)

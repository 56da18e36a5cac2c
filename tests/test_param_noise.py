"""Parameter-space noise: perturbations change the acting actor, sigma adapts the right way."""

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from atsd3_jax.agents.sd3.networks import Actor
from atsd3_jax.agents.sd3.param_noise import action_distance, adapt_sigma, perturb

ROOT = Path(__file__).resolve().parents[1]


def test_sigma_adapts_in_the_right_direction():
    sigma = jnp.asarray(1.55)
    np.testing.assert_allclose(float(adapt_sigma(sigma, jnp.asarray(0.01))), 1.55 / 1.05, rtol=1e-6)  # too far
    np.testing.assert_allclose(float(adapt_sigma(sigma, jnp.asarray(0.0001))), 1.55 * 1.05, rtol=1e-6)  # too close


def test_the_proportional_rule_scales_sigma_by_delta_over_the_distance_within_tenfold():
    def adapted(distance):
        return float(adapt_sigma(jnp.asarray(1e-3), jnp.asarray(distance), 0.001, 1.05, proportional=True))

    np.testing.assert_allclose(adapted(0.004), 2.5e-4, rtol=1e-6)  # 4x too far: a quarter
    np.testing.assert_allclose(adapted(0.0005), 2e-3, rtol=1e-6)  # half: twice
    np.testing.assert_allclose(adapted(1.8), 1e-4, rtol=1e-6)  # saturated: a tenth at most
    np.testing.assert_allclose(adapted(0.0), 1e-2, rtol=1e-6)  # no distance at all: ten times at most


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
    from atsd3_jax.agents.sd3 import param_noise
    from atsd3_jax.agents.sd3.learner import make_learner
    from atsd3_jax.config import AgentConfig

    agent = AgentConfig(actor_hidden=(16,), critic_hidden=(16,), actor_layer_norm=True, param_noise=True)
    learner = make_learner(5, 2, agent, 0.0, 1.0)
    state = learner.init(jax.random.PRNGKey(0))
    noise = param_noise.init(state.actor_params, jax.random.PRNGKey(1), 4, 0.3)
    obs = jnp.tile(jax.random.normal(jax.random.PRNGKey(2), (1, 5)), (4, 1))  # 4 envs in the same state
    clean = np.asarray(learner.policy(state, obs))
    noisy = np.asarray(learner.perturbed_policy(state, noise.env_actor_params, obs))
    assert noisy.shape == (4, 2) and not np.allclose(noisy, clean)
    assert len({tuple(np.round(a, 6)) for a in noisy}) == 4  # each env has its own perturbation


def _small_learner(**kw):
    from atsd3_jax.agents.sd3.learner import make_learner
    from atsd3_jax.config import AgentConfig

    agent = AgentConfig(actor_hidden=(32, 32), critic_hidden=(16,), actor_layer_norm=True, param_noise=True, **kw)
    learner = make_learner(6, 3, agent, 0.0, 1.0)
    return learner, learner.init(jax.random.PRNGKey(0))


def test_sigma_settles_where_the_distance_is_about_delta():
    """Plappert et al.: a perturbation of the current actors against the current actors. From
    Table 2's sigma_0 = 1.55 sigma falls while d > delta, then moves up and down around the sigma
    whose perturbations stray by delta (every adaptation shrank it before: d was measured against
    perturbations of older parameters)."""
    from atsd3_jax.agents.sd3 import param_noise

    delta = 0.01
    learner, state = _small_learner(param_noise_delta=delta)
    states = jax.random.normal(jax.random.PRNGKey(1), (256, 6))

    @jax.jit
    def one(noise, key):
        def distance_of(perturbed):
            return learner.perturbation_distance(state, perturbed, states)

        noise = param_noise.adapt(noise, state.actor_params, distance_of, key, 4, delta, 1.05)
        return noise, (noise.sigma, noise.distance)

    noise = param_noise.init(state.actor_params, jax.random.PRNGKey(2), 4, 1.55)
    _, (sigma, distance) = jax.lax.scan(one, noise, jax.random.split(jax.random.PRNGKey(3), 400))
    sigma, distance = np.asarray(sigma), np.asarray(distance)
    assert distance[0] > 10 * delta  # sigma_0 strays far: it must come down first
    late_sigma, late_distance = sigma[-150:], distance[-150:]
    steps = np.sign(np.diff(late_sigma))
    assert (steps > 0).sum() > 30 and (steps < 0).sum() > 30  # it moves both ways, not only down
    assert delta / 2 < float(np.exp(np.mean(np.log(late_distance)))) < 2 * delta
    assert late_sigma.max() / late_sigma.min() < 3  # settled, not drifting


def test_the_distance_compares_the_same_actor_the_clean_policy_selects():
    """SD3 acts with one of two actors per state; a perturbation that flips that choice must not
    count as distance: with sigma -> 0 the distance goes to 0 even where the actors disagree."""
    from atsd3_jax.agents.sd3.param_noise import perturb

    learner, state = _small_learner()
    states = jax.random.normal(jax.random.PRNGKey(1), (256, 6))
    actions = np.asarray(learner.networks.actors(state.actor_params, learner.features(state, states)))
    assert np.abs(actions[0] - actions[1]).mean() > 0.01  # the two actors act differently
    tiny = perturb(state.actor_params, jax.random.PRNGKey(4), jnp.asarray(1e-6))
    assert float(learner.perturbation_distance(state, tiny, states)) < 1e-4
    larger = perturb(state.actor_params, jax.random.PRNGKey(4), jnp.asarray(0.1))
    assert float(learner.perturbation_distance(state, larger, states)) > 1e-3


def test_sigma_settles_on_the_at_sd3_preset_with_the_proportional_rule():
    """configs/at_sd3.yaml (sigma_0 1.55, delta 0.001, AT_SD3's attention and autoencoder) on the
    pendulum, adapting every 5 env steps by delta / d: sigma comes down the four orders of magnitude
    to where d is about delta within the first third of the run and stays there, moving both ways.
    Plappert's factor of 1.05 needs about 240 adaptations for that (benchmarks/HISTORY.md section 13)."""
    from atsd3_jax.agents.sd3.train import train
    from atsd3_jax.config import load_config

    delta = 0.001
    overrides = {
        "env_name": "pendulum", "agent.batch_size": 64, "agent.param_noise_interval": 5,
        "agent.param_noise_adaptation": "proportional", "train.num_envs": 8, "train.steps_per_chunk": 25,
        "train.replay_ratio": 0.25, "train.warmup_transitions": 800, "train.buffer_capacity": 4800,
        "train.total_env_steps": 4800, "train.eval_envs": 0,
    }  # fmt: skip
    config = load_config(ROOT / "configs" / "at_sd3.yaml", overrides)
    assert config.agent.param_noise_sigma == 1.55 and config.agent.param_noise_delta == delta
    result = train(config, progress=lambda r: None)
    # it trains without NaN (what tests/test_at_sd3.py checks of the other presets)
    for record in result.history:
        assert all(np.isfinite(v) for v in record.values() if isinstance(v, float)), record
    assert result.history[-1]["learner/reconstruction_loss"] > 0 and result.history[-1]["learner/actor_step"] > 0
    leaves = [np.asarray(x) for x in jax.tree.leaves(jax.device_get(result.state.learner))]
    assert all(np.all(np.isfinite(x)) for x in leaves if np.issubdtype(x.dtype, np.floating))
    assert result.trainer.networks.critic.obs_size == 3  # actor and critic see the 3-d latent
    sigma = np.array([r["param_noise/sigma"] for r in result.history])  # chunk means, 5 adaptations each
    distance = np.array([r["param_noise/distance"] for r in result.history])
    late_sigma, late_distance = sigma[len(sigma) // 3 :], distance[len(distance) // 3 :]
    assert late_sigma.max() < 1e-2  # came down from 1.55
    assert delta / 2 < float(np.exp(np.mean(np.log(late_distance)))) < 2 * delta
    steps = np.sign(np.diff(late_sigma))
    assert (steps > 0).sum() >= 3 and (steps < 0).sum() >= 3  # up and down: settled, not in transit


def test_sigma_settles_inside_the_training_loop():
    """In training, adaptations every 2 env steps from sigma_0 = 0.3: sigma comes to where the
    perturbation of the current actors strays by about delta = 0.05 (and stays there)."""
    from test_train import PENDULUM

    from atsd3_jax.agents.sd3.train import train
    from atsd3_jax.config import make_config

    delta = 0.05
    overrides = {
        **PENDULUM, "agent.param_noise": True, "agent.actor_layer_norm": True, "agent.param_noise_interval": 2,
        "agent.param_noise_sigma": 0.3, "agent.param_noise_delta": delta,
        "train.total_env_steps": 4800, "train.warmup_transitions": 800, "train.eval_envs": 0, "train.num_seeds": 1,
    }  # fmt: skip
    result = train(make_config(overrides), progress=lambda r: None)
    final_sigma = float(jax.device_get(result.state.noise.sigma)[0])
    final_distance = float(jax.device_get(result.state.noise.distance)[0])
    assert 0.3 / 1.05**250 < final_sigma < 0.3  # 299 adaptations: came down, but not all the way
    assert delta / 2.5 < final_distance < 2.5 * delta
    assert delta / 2 < result.history[-1]["param_noise/distance"] < 2 * delta  # mean over the last chunk

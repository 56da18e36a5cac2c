"""AT_SD3's parts inside the learner: attention and autoencoder features, where gradients flow."""

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from atsd3_jax.agents.sd3 import replay_buffer as rb
from atsd3_jax.agents.sd3.learner import make_learner
from atsd3_jax.agents.sd3.representation import Representation
from atsd3_jax.config import AgentConfig, make_config

OBS, ACT = 6, 2


def _agent(**kw):
    small = {"actor_hidden": (16,), "critic_hidden": (16,), "ae_encoder_hidden": (16, 8), "ae_decoder_hidden": (8,)}
    return AgentConfig(batch_size=32, **{**small, **kw})


@pytest.fixture(scope="module")
def buffer():
    n = 128
    k = jax.random.split(jax.random.PRNGKey(0), 4)
    data = rb.Transition(
        jax.random.normal(k[0], (n, OBS)), jax.random.uniform(k[1], (n, ACT)), jax.random.normal(k[2], (n,)),
        jnp.ones((n,)), jax.random.normal(k[3], (n, OBS)),
    )  # fmt: skip
    return rb.add(rb.init(n, jax.tree.map(lambda x: x[0], data), obs_dtype=jnp.float32), data)


def test_feature_sizes():
    assert make_learner(OBS, ACT, _agent(), 0, 1).networks.critic.obs_size == OBS
    assert make_learner(OBS, ACT, _agent(autoencoder=True), 0, 1).networks.critic.obs_size == 3
    paper = _agent(autoencoder=True, ae_paper_features=True)
    assert make_learner(OBS, ACT, paper, 0, 1).networks.critic.obs_size == 100


def test_reconstruction_loss_falls_on_a_fixed_batch(buffer):
    rep = Representation(OBS, _agent(autoencoder=True, ae_latent_size=3))
    params = rep.init(jax.random.PRNGKey(1))
    obs = buffer.data.obs[:64]
    opt = optax.adam(1e-2)
    opt_state = opt.init(params)

    @jax.jit
    def step(params, opt_state):
        loss, grads = jax.value_and_grad(rep.reconstruction_loss)(params, obs)
        updates, opt_state = opt.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), opt_state, loss

    losses = []
    for _ in range(300):
        params, opt_state, loss = step(params, opt_state)
        losses.append(float(loss))
    assert losses[-1] < 0.6 * losses[0], (losses[0], losses[-1])


def _ae_step_on_reconstruction_only(learner, state, buffer, key):
    """What the autoencoder becomes if only its reconstruction loss trains it (TD3: one group): it
    reconstructs what it encodes, the normalised s'' of the minibatch, not the raw s."""
    batch_key, _, pair_key = jax.random.split(key, 3)
    rep, size = learner.representation, learner.agent.batch_size
    obs = rb.sample(buffer, batch_key, size).obs
    pairs = rep.sample_pairs(buffer, pair_key, size)
    inputs = rep.inputs(state.ae_params, state.critic_params, obs, pairs, learner.networks, state.obs_stats)
    grads = jax.grad(rep.reconstruction_loss)(state.ae_params, inputs)
    updates, _ = learner.ae_optimizer.update(grads, state.ae_opt_state, state.ae_params)
    return optax.apply_updates(state.ae_params, updates)


@pytest.mark.parametrize("critic_gradient", [False, True])
def test_actor_gradient_never_reaches_the_encoder_and_the_critic_only_when_asked(buffer, critic_gradient):
    agent = _agent(algorithm="td3", autoencoder=True, attention=True, ae_critic_gradient=critic_gradient)
    learner = make_learner(OBS, ACT, agent, 0.0, 1.0)
    state = learner.init(jax.random.PRNGKey(2))
    key = jax.random.PRNGKey(3)
    new, metrics = jax.jit(learner.update)(state, buffer, key)
    assert float(metrics["learner/reconstruction_loss"]) > 0
    expected = _ae_step_on_reconstruction_only(learner, state, buffer, key)
    same = all(
        np.allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-7)
        for a, b in zip(jax.tree.leaves(new.ae_params), jax.tree.leaves(expected), strict=True)
    )
    assert same == (not critic_gradient)  # the actor's gradient is never in it; the critic's only if asked


def test_the_autoencoder_reconstructs_the_normalised_reconstructed_state(buffer):
    """It is trained on what it is applied to: with attention s'' (about 2x the scale of s), not s."""
    agent = _agent(algorithm="td3", autoencoder=True, attention=True, ae_critic_gradient=False)
    learner = make_learner(OBS, ACT, agent, 0.0, 1.0)
    state = learner.init(jax.random.PRNGKey(2))
    stats = learner.representation.update_stats(state.obs_stats, buffer.data.obs)
    state = state.replace(obs_stats=stats)
    new, _ = jax.jit(learner.update)(state, buffer, jax.random.PRNGKey(3))
    expected = _ae_step_on_reconstruction_only(learner, state, buffer, jax.random.PRNGKey(3))
    for a, b in zip(jax.tree.leaves(new.ae_params), jax.tree.leaves(expected), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-7)
    raw_target = jax.grad(learner.representation.reconstruction_loss)(
        state.ae_params, rb.sample(buffer, jax.random.split(jax.random.PRNGKey(3), 3)[0], 32).obs
    )
    updates, _ = learner.ae_optimizer.update(raw_target, state.ae_opt_state, state.ae_params)
    raw = optax.apply_updates(state.ae_params, updates)
    assert not all(np.allclose(a, b) for a, b in zip(jax.tree.leaves(new.ae_params), jax.tree.leaves(raw), strict=True))


def test_attention_scores_never_train_the_scoring_critic(buffer):
    """The features' gradient w.r.t. the critics is 0: the scores' gradient is stopped (SPEC.md)."""
    agent = _agent(algorithm="sd3", attention=True, autoencoder=True)
    learner = make_learner(OBS, ACT, agent, 0.0, 1.0)
    state = learner.init(jax.random.PRNGKey(2))
    rep, obs = learner.representation, buffer.data.obs[:16]
    pairs = rep.sample_pairs(buffer, jax.random.PRNGKey(4), 16)

    def total(critic_params):
        return jnp.sum(rep.features(state.ae_params, critic_params, obs, pairs, learner.networks, state.obs_stats))

    grads = jax.grad(total)(state.critic_params)
    assert all(float(jnp.max(jnp.abs(g))) == 0.0 for g in jax.tree.leaves(grads))
    with pytest.raises(KeyError, match=r"unknown config key .agent\.attention_stop_gradient"):  # the option is gone
        make_config({"agent.attention_stop_gradient": False})


def _allclose(a, b) -> bool:
    return all(np.allclose(np.asarray(x), np.asarray(y), rtol=1e-5, atol=1e-7)
               for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True))  # fmt: skip


def test_the_target_encoder_follows_the_online_one_by_tau_and_encodes_the_targets(buffer):
    """agent.ae_target_tau: a Polyak copy of the autoencoder (none without it) moves by tau at each
    of its updates (TD3: one a learner update), and it, not the online encoder, encodes the TD
    target's next states."""
    plain = make_learner(OBS, ACT, _agent(algorithm="td3", autoencoder=True, attention=True), 0.0, 1.0)
    assert jax.tree.leaves(plain.init(jax.random.PRNGKey(2)).target_ae_params) == []
    tau = 0.25
    learner = make_learner(OBS, ACT, _agent(algorithm="td3", autoencoder=True, attention=True, ae_target_tau=tau), 0, 1)
    state = learner.init(jax.random.PRNGKey(2))
    assert _allclose(state.target_ae_params, state.ae_params)  # it starts as the online encoder
    update = jax.jit(learner.update)
    new, metrics = update(state, buffer, jax.random.PRNGKey(3))
    moved = jax.tree.map(lambda t, o: t + tau * (o - t), state.ae_params, new.ae_params)
    assert _allclose(new.target_ae_params, moved) and not _allclose(new.target_ae_params, new.ae_params)
    # the same update from the same state, the plain learner's: identical while the two encoders agree
    _, plain_metrics = jax.jit(plain.update)(state.replace(target_ae_params={}), buffer, jax.random.PRNGKey(3))
    assert float(plain_metrics["learner/target_mean"]) == pytest.approx(float(metrics["learner/target_mean"]))
    # a different target encoder gives different targets; the online one's features stay as they were
    shifted = state.replace(target_ae_params=jax.tree.map(lambda x: 1.5 * x, state.ae_params))
    _, shifted_metrics = update(shifted, buffer, jax.random.PRNGKey(3))
    assert float(shifted_metrics["learner/target_mean"]) != pytest.approx(float(metrics["learner/target_mean"]))
    assert float(shifted_metrics["learner/q_mean"]) == pytest.approx(float(metrics["learner/q_mean"]))


def test_the_bounded_latent_is_the_tanh_of_the_unbounded_one(buffer):
    """agent.ae_latent_tanh: the same parameters, the latent through tanh, inside (-1, 1)."""
    bounded = Representation(OBS, _agent(autoencoder=True, ae_latent_tanh=True))
    unbounded = Representation(OBS, _agent(autoencoder=True))
    params = unbounded.init(jax.random.PRNGKey(5))
    scaled = jax.tree.map(lambda x: 4.0 * x, params)  # a latent well beyond +/- 1
    obs = buffer.data.obs[:32]
    latent = np.asarray(unbounded.encode(scaled, obs))
    assert np.max(np.abs(latent)) > 1.5
    np.testing.assert_allclose(np.asarray(bounded.encode(scaled, obs)), np.tanh(latent), rtol=1e-6, atol=1e-7)


def test_observations_are_normalised_by_running_statistics(buffer):
    agent = _agent(algorithm="td3")
    learner = make_learner(OBS, ACT, agent, 0.0, 1.0)
    state = learner.init(jax.random.PRNGKey(2))
    obs = 5.0 + 3.0 * buffer.data.obs
    state = learner.update_stats(state, obs)
    np.testing.assert_allclose(np.asarray(state.obs_stats.mean), np.asarray(obs.mean(0)), rtol=1e-5)
    np.testing.assert_allclose(np.asarray(state.obs_stats.std), np.asarray(obs.std(0)), rtol=1e-4)
    features = np.asarray(learner.features(state, obs))
    np.testing.assert_allclose(features.mean(0), 0.0, atol=1e-5)
    np.testing.assert_allclose(features.std(0), 1.0, rtol=1e-4)
    off = make_learner(OBS, ACT, _agent(algorithm="td3", normalize_observations=False), 0.0, 1.0)
    off_state = off.init(jax.random.PRNGKey(2))
    assert off_state.obs_stats is None and off.update_stats(off_state, obs).obs_stats is None
    np.testing.assert_array_equal(np.asarray(off.features(off_state, obs)), np.asarray(obs))


def test_paper_features_train_through_the_actor(buffer):
    agent = _agent(algorithm="td3", autoencoder=True, ae_paper_features=True, ae_critic_gradient=False)
    learner = make_learner(OBS, ACT, agent, 0.0, 1.0)
    state = learner.init(jax.random.PRNGKey(2))
    new, metrics = jax.jit(learner.update)(state, buffer, jax.random.PRNGKey(3))
    assert float(metrics["learner/reconstruction_loss"]) == 0.0  # no reconstruction target in that reading
    moved = [
        not np.array_equal(a, b)
        for a, b in zip(jax.tree.leaves(state.ae_params), jax.tree.leaves(new.ae_params), strict=True)
    ]
    assert all(moved)  # the actor's gradient is what trains it


def test_attention_acting_uses_the_pairs(buffer):
    agent = _agent(algorithm="sd3", attention=True, attention_temperature=0.5)
    learner = make_learner(OBS, ACT, agent, 0.0, 1.0)
    state = learner.init(jax.random.PRNGKey(4))
    obs = jax.random.normal(jax.random.PRNGKey(5), (8, OBS))
    pairs_a = learner.representation.sample_pairs(buffer, jax.random.PRNGKey(6), 8)
    pairs_b = learner.representation.sample_pairs(buffer, jax.random.PRNGKey(7), 8)
    a, b = learner.policy(state, obs, pairs_a), learner.policy(state, obs, pairs_b)
    assert a.shape == (8, ACT) and not np.allclose(np.asarray(a), np.asarray(b))
    per_state = make_learner(OBS, ACT, _agent(attention=True, attention_shared_pairs=False), 0.0, 1.0)
    pairs = per_state.representation.sample_pairs(buffer, jax.random.PRNGKey(6), 8)
    assert pairs[0].shape == (8, 10, OBS)
    assert per_state.policy(per_state.init(jax.random.PRNGKey(4)), obs, pairs).shape == (8, ACT)
    _, metrics = jax.jit(learner.update)(state, buffer, jax.random.PRNGKey(8))
    assert all(np.isfinite(float(v)) for v in metrics.values())


def test_the_actor_can_act_on_s_while_the_critics_see_the_reconstruction(buffer):
    """``agent.attention_actor=false``: the actor acts on phi(s), so the pairs do not change its
    action, while the critics score phi(s''); the actor's loss and target pair them the same way."""
    from atsd3_jax.agents.sd3 import losses
    from atsd3_jax.agents.sd3.networks import member

    agent = _agent(algorithm="td3", attention=True, autoencoder=True, attention_actor=False)
    learner = make_learner(OBS, ACT, agent, 0.0, 1.0)
    state = learner.init(jax.random.PRNGKey(4))
    state = learner.update_stats(state, buffer.data.obs)
    rep, obs = learner.representation, jax.random.normal(jax.random.PRNGKey(5), (8, OBS))
    pairs_a, pairs_b = (rep.sample_pairs(buffer, jax.random.PRNGKey(k), 8) for k in (6, 7))
    a, b = learner.policy(state, obs, pairs_a), learner.policy(state, obs, pairs_b)
    own = rep.encode(state.ae_params, rep.normalize(state.obs_stats, obs))
    expected = learner.networks.actor.apply(member(state.actor_params, 0), own)
    np.testing.assert_allclose(np.asarray(a), np.asarray(expected), rtol=1e-6)
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    reconstructed = learner.features(state, obs, pairs_a)
    assert not np.allclose(np.asarray(reconstructed), np.asarray(own))  # the critics' input differs

    actor, critic = member(state.actor_params, 0), member(state.critic_params, 0)
    q = learner.networks.critic.apply(critic, reconstructed, learner.networks.actor.apply(actor, own))
    loss = losses.actor_loss(actor, critic, own, learner.networks, critic_obs=reconstructed)
    np.testing.assert_allclose(float(loss), -float(jnp.mean(q)), rtol=1e-6)
    ddpg = AgentConfig(algorithm="ddpg")  # K = 1, no target noise: y = r + gamma d min_j Q'_j(s'', pi'(s))
    batch = rb.Transition(reconstructed, a, jnp.ones(8), jnp.ones(8), reconstructed)
    target = losses.target_values(actor, state.critic_params, batch, jax.random.PRNGKey(0), learner.networks, ddpg, own)
    next_action = learner.networks.actor.apply(actor, own)
    q_next = jnp.min(learner.networks.critics(state.critic_params, reconstructed, next_action), axis=0)
    np.testing.assert_allclose(np.asarray(target), np.asarray(1.0 + ddpg.gamma * q_next), rtol=1e-5)

    new, metrics = jax.jit(learner.update)(state, buffer, jax.random.PRNGKey(8))
    assert all(np.isfinite(float(v)) for v in metrics.values())
    paper = make_learner(OBS, ACT, _agent(algorithm="td3", attention=True, autoencoder=True), 0.0, 1.0)
    paper_new, _ = jax.jit(paper.update)(state, buffer, jax.random.PRNGKey(8))
    assert not np.allclose(  # the same state and minibatch: the actor's input is what differs
        np.asarray(jax.tree.leaves(new.actor_params)[0]), np.asarray(jax.tree.leaves(paper_new.actor_params)[0])
    )
    with pytest.raises(ValueError, match=r"agent\.attention_actor"):
        make_config({"agent.attention": False, "agent.attention_actor": False})


# ----- training with the AT_SD3 parts (measured learning curves: benchmarks/HISTORY.md section 5)
# configs/at_sd3.yaml itself trains on the pendulum with the same checks in
# tests/test_param_noise.py::test_sigma_settles_on_the_at_sd3_preset_with_the_proportional_rule
@pytest.mark.parametrize("preset", ["sd3_ae"])
def test_trains_on_the_pendulum_without_nan(preset):
    from pathlib import Path

    from test_train import PENDULUM

    from atsd3_jax import load_config
    from atsd3_jax.agents.sd3.train import train

    configs = Path(__file__).resolve().parents[1] / "configs"
    overrides = {**PENDULUM, "train.total_env_steps": 3200, "train.eval_every_chunks": 2}  # 1 warm-up chunk, 1 training
    result = train(load_config(configs / f"{preset}.yaml", overrides), progress=lambda r: None)
    for record in result.history:
        assert all(np.all(np.isfinite(v)) for v in record.values() if isinstance(v, float | list)), record
    assert result.history[-1]["learner/reconstruction_loss"] > 0
    assert all(np.all(np.isfinite(x)) for x in jax.tree.leaves(jax.device_get(result.state.learner)))
    assert result.trainer.networks.critic.obs_size == 3  # actor and critic see the 3-d latent


SD3_AE = {"agent.attention": False, "agent.param_noise": False, "agent.actor_layer_norm": False}


# AT_SD3 itself (the smoke preset as it is) trains the leg through the CLI in
# tests/test_runs.py::test_cli_smoke_run_on_the_leg, with the same checks; the autoencoder is part of it.
@pytest.mark.extended  # 109 s on CI's cold cache; `pytest -m extended`
@pytest.mark.parametrize("variant", ["sd3_ae"])
def test_smoke_preset_trains_the_leg_without_nan(variant):
    from pathlib import Path

    from atsd3_jax import load_config
    from atsd3_jax.agents.sd3.train import train

    overrides = {"train.eval_envs": 0, **(SD3_AE if variant == "sd3_ae" else {})}
    config = load_config(Path(__file__).resolve().parents[1] / "configs" / "smoke.yaml", overrides)
    assert config.agent.autoencoder and config.agent.attention == (variant == "at_sd3")
    result = train(config, progress=lambda r: None)
    assert len(result.history) == 4 and result.history[-1]["updates"] == 10
    for record in result.history:
        assert all(np.isfinite(v) for v in record.values() if isinstance(v, float)), record
    assert all(np.all(np.isfinite(x)) for x in jax.tree.leaves(jax.device_get(result.state.learner)))

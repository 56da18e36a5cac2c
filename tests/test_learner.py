"""The SD3-family learner: targets against NumPy, the variants, member bookkeeping, acting."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from atsd3_jax.agents.sd3 import losses
from atsd3_jax.agents.sd3 import replay_buffer as rb
from atsd3_jax.agents.sd3.learner import Learner
from atsd3_jax.agents.sd3.networks import Critic, make_networks, member
from atsd3_jax.config import AgentConfig

OBS, ACT, B = 5, 3, 6


def _agent(**kw):
    return AgentConfig(actor_hidden=(8, 7), critic_hidden=(9, 6), num_noise_samples=11, **kw)


def _np_mlp(params, x, out_tanh=False):
    layers = [params[k] for k in sorted(params, key=lambda k: int(k.split("_")[1]))]
    for i, layer in enumerate(layers):
        x = x @ np.asarray(layer["kernel"], np.float64) + np.asarray(layer["bias"], np.float64)
        if i < len(layers) - 1:
            x = np.maximum(x, 0)
    return np.tanh(x) if out_tanh else x


def _np_actor(params, obs, low, high):
    return low + 0.5 * (_np_mlp(params["params"]["MLP_0"], obs, out_tanh=True) + 1) * (high - low)


def _np_critic(params, obs, act):
    p = params["params"]
    x = np.concatenate([obs, act], axis=-1) @ np.asarray(p["input_kernel"], np.float64) + np.asarray(p["input_bias"])
    return _np_mlp(p["trunk"], np.maximum(x, 0))[..., 0]


def _batch(key):
    k = jax.random.split(key, 4)
    return rb.Transition(
        jax.random.normal(k[0], (B, OBS)),
        jax.random.uniform(k[1], (B, ACT)),
        jax.random.normal(k[2], (B,)),
        jnp.array([1.0, 0.0, 1.0, 1.0, 0.0, 1.0]),
        jax.random.normal(k[3], (B, OBS)),
    )


def _np_softmax_value(q, beta, log_p=None):
    logits = beta * q - (0 if log_p is None else log_p)
    w = np.exp(logits - logits.max(-1, keepdims=True))
    return (w * q).sum(-1) / w.sum(-1)


@pytest.mark.parametrize(
    "algorithm, importance_sampling, beta, noise_clip",
    [("sd3", False, 0.05, 0.5), ("sd3", True, 0.05, 0.5), ("sd3", True, 0.05, 0.1), ("sd3", False, 3.0, 0.5),
     ("td3", False, 0.05, 0.5), ("ddpg", False, 0.05, 0.5)],
)  # fmt: skip
def test_target_matches_numpy(algorithm, importance_sampling, beta, noise_clip):
    """The target against NumPy; importance weights use the density of the noise before its clip
    (SD3's code: calc_pdf, then clamp), which a clip at half the std makes differ from after it."""
    agent = _agent(algorithm=algorithm, importance_sampling=importance_sampling, softmax_beta=beta,
                   noise_clip=noise_clip)  # fmt: skip
    nets = make_networks(OBS, ACT, agent, -1.0, 2.0)
    actor_params, critic_params = nets.init(jax.random.PRNGKey(0))
    batch, key = _batch(jax.random.PRNGKey(1)), jax.random.PRNGKey(2)
    actor0 = member(actor_params, 0)
    y = losses.target_values(actor0, critic_params, batch, key, nets, agent)

    k = agent.target_samples
    assert k == (11 if algorithm == "sd3" else 1)
    unit = 1.5  # noise sizes are fractions of the half action range (-1, 2): SD3's code
    std = 0.0 if algorithm == "ddpg" else agent.policy_noise * unit
    normal = np.asarray(jax.random.normal(key, (B, k, ACT)), np.float64)
    raw_noise = std * normal
    noise = np.clip(raw_noise, -agent.noise_clip * unit, agent.noise_clip * unit)
    b = jax.tree.map(lambda x: np.asarray(x, np.float64), batch)
    a = _np_actor(actor0, b.next_obs, -1.0, 2.0)
    actions = np.clip(a[:, None, :] + noise, -1.0, 2.0)
    qs = [
        _np_critic(member(critic_params, i), b.next_obs[:, None, :].repeat(k, 1), actions)
        for i in range(nets.num_critics)
    ]
    q = np.min(qs, axis=0)
    log_p = None
    if importance_sampling:
        log_p = (-0.5 * (raw_noise / std) ** 2 - np.log(std) - 0.5 * np.log(2 * np.pi)).sum(-1)
    expected = b.reward + agent.gamma * b.discount * _np_softmax_value(q, beta, log_p)
    np.testing.assert_allclose(np.asarray(y), expected, rtol=2e-5, atol=2e-5)
    if algorithm != "sd3":  # one sample: the softmax is that sample's value
        np.testing.assert_allclose(np.asarray(y), b.reward + agent.gamma * b.discount * q[:, 0], rtol=2e-5, atol=2e-5)


def test_absolute_noise_scale_uses_action_units():
    """``agent.noise_scale: absolute``: the target noise std is policy_noise itself, not a fraction
    of the half range (a clip of 0 then leaves the target actor's action unchanged)."""
    nets_args = (OBS, ACT)
    for scale, expected_unit in (("absolute", 1.0), ("range", 1.5)):
        agent = _agent(algorithm="td3", noise_scale=scale)
        assert agent.noise_unit(-1.0, 2.0) == expected_unit
    agent = _agent(algorithm="td3", noise_scale="absolute", noise_clip=0.0)
    nets = make_networks(*nets_args, agent, -1.0, 2.0)
    actor_params, critic_params = nets.init(jax.random.PRNGKey(0))
    batch = _batch(jax.random.PRNGKey(1))
    y = losses.target_values(member(actor_params, 0), critic_params, batch, jax.random.PRNGKey(2), nets, agent)
    next_action = nets.actor.apply(member(actor_params, 0), batch.next_obs)
    q = jnp.min(nets.critics(critic_params, batch.next_obs, next_action), axis=0)
    np.testing.assert_allclose(np.asarray(y), np.asarray(batch.reward + agent.gamma * batch.discount * q), rtol=1e-5)


def test_critic_layer_norm_keeps_the_split_first_layer_exact():
    critic = Critic(OBS, ACT, (9, 6), layer_norm=True)
    obs, act = (
        jax.random.normal(jax.random.PRNGKey(0), (4, OBS)),
        jax.random.uniform(jax.random.PRNGKey(1), (4, 7, ACT)),
    )
    params = critic.init(jax.random.PRNGKey(2), obs, act[:, 0])
    assert {"input_norm", "trunk"} <= set(params["params"])
    emb = critic.apply(params, obs, method=Critic.embed)
    many = critic.apply(params, emb[:, None, :], act, method=Critic.head)
    direct = jnp.stack([critic.apply(params, obs, act[:, k]) for k in range(7)], axis=1)
    np.testing.assert_allclose(np.asarray(many), np.asarray(direct), rtol=1e-5, atol=1e-6)


def test_critic_embed_and_head_equal_the_concatenated_mlp():
    critic = Critic(OBS, ACT, (9, 6))
    obs, act = (
        jax.random.normal(jax.random.PRNGKey(0), (4, OBS)),
        jax.random.uniform(jax.random.PRNGKey(1), (4, 7, ACT)),
    )
    params = critic.init(jax.random.PRNGKey(2), obs, act[:, 0])
    emb = critic.apply(params, obs, method=Critic.embed)
    many = critic.apply(params, emb[:, None, :], act, method=Critic.head)
    expected = _np_critic(params, np.asarray(obs)[:, None, :].repeat(7, 1), np.asarray(act))
    np.testing.assert_allclose(np.asarray(many), expected, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.asarray(critic.apply(params, obs, act[:, 0])), expected[:, 0], rtol=1e-5, atol=1e-6)


@pytest.fixture(scope="module")
def filled_buffer():
    n = 64
    k = jax.random.split(jax.random.PRNGKey(3), 4)
    data = rb.Transition(
        jax.random.normal(k[0], (n, OBS)),
        jax.random.uniform(k[1], (n, ACT)),
        jax.random.normal(k[2], (n,)),
        jnp.ones((n,)),
        jax.random.normal(k[3], (n, OBS)),
    )
    buf = rb.init(n, jax.tree.map(lambda x: x[0], data), obs_dtype=jnp.float32)
    return rb.add(buf, data)


def _changed(a, b):
    return [
        bool(np.any(np.asarray(x) != np.asarray(y)))
        for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True)
    ]


@pytest.mark.parametrize("algorithm, actors, critics", [("sd3", 2, 2), ("td3", 1, 2), ("ddpg", 1, 1)])
def test_variants_train_their_members(algorithm, actors, critics, filled_buffer):
    agent = _agent(algorithm=algorithm, batch_size=16, actor_learning_rate=1e-2, critic_learning_rate=1e-2)
    learner = Learner(make_networks(OBS, ACT, agent, 0.0, 1.0), agent)
    state0 = learner.init(jax.random.PRNGKey(0))
    assert jax.tree.leaves(state0.actor_params)[0].shape[0] == actors
    assert jax.tree.leaves(state0.critic_params)[0].shape[0] == critics
    update = jax.jit(learner.update)
    state1, metrics = update(state0, filled_buffer, jax.random.PRNGKey(1))
    assert all(np.isfinite(float(v)) for v in metrics.values())
    for m in range(critics):  # every critic and its target moves each update
        assert all(_changed(member(state0.critic_params, m), member(state1.critic_params, m)))
        assert all(_changed(member(state0.target_critic_params, m), member(state1.target_critic_params, m)))
    for m in range(actors):  # update 0 is an actor update in every variant
        assert all(_changed(member(state0.actor_params, m), member(state1.actor_params, m)))
    state2, _ = update(state1, filled_buffer, jax.random.PRNGKey(2))
    actor_moved = all(_changed(state1.actor_params, state2.actor_params))
    targets_moved = all(_changed(state1.target_actor_params, state2.target_actor_params))
    assert actor_moved == targets_moved == (algorithm != "td3")  # TD3 delays actor and targets (every 2nd)
    assert int(state2.num_updates) == 2


def test_sd3_halves_use_their_own_members(filled_buffer):
    """Half i steps critic i's and actor i's own Adam state: after one update every member counts one step."""
    agent = _agent(algorithm="sd3", batch_size=16)
    learner = Learner(make_networks(OBS, ACT, agent, 0.0, 1.0), agent)
    state, _ = jax.jit(learner.update)(learner.init(jax.random.PRNGKey(0)), filled_buffer, jax.random.PRNGKey(1))
    counts = [x for x in jax.tree.leaves(state.critic_opt_state) if x.dtype == jnp.int32]
    assert counts and all(np.array_equal(np.asarray(c), [1, 1]) for c in counts)
    counts = [x for x in jax.tree.leaves(state.actor_opt_state) if x.dtype == jnp.int32]
    assert counts and all(np.array_equal(np.asarray(c), [1, 1]) for c in counts)


def test_policy_acts_with_the_actor_its_critic_prefers():
    agent = _agent(algorithm="sd3")
    nets = make_networks(OBS, ACT, agent, 0.0, 1.0)
    learner = Learner(nets, agent)
    mixed = 0
    for seed in range(6):
        state = learner.init(jax.random.PRNGKey(seed))
        obs = jax.random.normal(jax.random.PRNGKey(100 + seed), (64, OBS)) * 3
        action = np.asarray(learner.policy(state, obs))
        features = learner.features(state, obs)  # obs normalised by the (initial) running statistics
        actions = np.asarray(nets.actors(state.actor_params, features))
        scores = np.stack(
            [np.asarray(nets.critic.apply(member(state.critic_params, i), features, actions[i])) for i in range(2)]
        )
        expected = np.where((scores[1] > scores[0])[:, None], actions[1], actions[0])
        np.testing.assert_allclose(action, expected, rtol=1e-6)
        mixed += 0 < int((scores[1] > scores[0]).sum()) < 64  # both actors picked for this init
    assert mixed >= 1
    noisy = np.asarray(learner.explore(state, obs, jax.random.PRNGKey(6)))
    assert noisy.min() >= 0.0 and noisy.max() <= 1.0 and not np.allclose(noisy, action)


def test_agent_config_variants():
    sd3, td3, ddpg = (dataclasses.replace(AgentConfig(), algorithm=a) for a in ("sd3", "td3", "ddpg"))
    assert (sd3.num_actors, sd3.num_critics, sd3.target_samples, sd3.actor_delay) == (2, 2, 50, 1)
    assert (td3.num_actors, td3.num_critics, td3.target_samples, td3.actor_delay) == (1, 2, 1, 2)
    assert (ddpg.num_actors, ddpg.num_critics, ddpg.target_samples, ddpg.target_noise) == (1, 1, 1, 0.0)


def test_residual_penalty_is_td3_bc_shaped():
    """w > 0: -Q / mean|Q| + w mean((a / scale)^2), the Q scale not differentiated."""
    agent = _agent(algorithm="td3")
    nets = make_networks(OBS, ACT, agent, -0.2, 0.2)
    actor_params, critic_params = nets.init(jax.random.PRNGKey(0))
    obs = jax.random.normal(jax.random.PRNGKey(1), (B, OBS))
    actor, critic = member(actor_params, 0), member(critic_params, 0)
    action = nets.actor.apply(actor, obs)
    q = nets.critic.apply(critic, obs, action)
    expected = -np.mean(q) / np.mean(np.abs(q)) + 0.5 * np.mean((np.asarray(action) / 0.2) ** 2)
    got = losses.actor_loss(actor, critic, obs, nets, action_penalty=0.5, action_scale=0.2)
    np.testing.assert_allclose(float(got), expected, rtol=1e-5)
    assert float(losses.actor_loss(actor, critic, obs, nets)) == pytest.approx(-float(np.mean(q)), rel=1e-5)


def test_actor_warmup_updates_train_the_critics_only(filled_buffer):
    agent = _agent(algorithm="sd3", actor_warmup_updates=2)
    learner = Learner(make_networks(OBS, ACT, agent, 0.0, 1.0), agent)
    state = learner.init(jax.random.PRNGKey(0))
    update = jax.jit(learner.update)
    moved, logs = [], []
    for k in range(3):
        new, log = update(state, filled_buffer, jax.random.PRNGKey(k))
        actor_moved, critic_moved = (
            any(_changed(state.actor_params, new.actor_params)),
            any(_changed(state.critic_params, new.critic_params)),
        )
        moved.append((actor_moved, critic_moved))
        logs.append(log)
        state = new
    assert moved == [(False, True), (False, True), (True, True)]
    # the logged action change per update follows: 0 while the actor waits, > 0 once it moves;
    # the gradients' norms are logged from the first update (the actor's computed, not applied)
    assert [float(log["learner/actor_step"]) > 0 for log in logs] == [False, False, True]
    assert all(float(log["learner/critic_grad_norm"]) > 0 and float(log["learner/actor_grad_norm"]) > 0 for log in logs)
    assert float(logs[0]["learner/actor_input_rms"]) > 0


def test_actor_learning_rate_decays_over_the_actors_own_updates(filled_buffer):
    """agent.actor_lr_decay_updates: the cosine decay counts the actor's updates (not the critics'
    warm-up), and at its end the step size is the final fraction (here 0: the actor stops)."""
    agent = _agent(algorithm="sd3", actor_warmup_updates=1, actor_lr_decay_updates=2, actor_lr_final_fraction=0.0)
    learner = Learner(make_networks(OBS, ACT, agent, 0.0, 1.0), agent)
    state = learner.init(jax.random.PRNGKey(0))
    update = jax.jit(learner.update)
    moved = []
    for k in range(5):
        new, _ = update(state, filled_buffer, jax.random.PRNGKey(k))
        moved.append((any(_changed(state.actor_params, new.actor_params)),
                      all(_changed(state.critic_params, new.critic_params))))  # fmt: skip
        state = new
    assert moved == [(False, True), (True, True), (True, True), (False, True), (False, True)]


def test_the_step_factor_scales_every_optimisers_step(filled_buffer):
    """LearnerState.step_log_scale (train.rollback_step_factor): log 0 is the configured steps, and
    log f multiplies the actor's, the critics' and the autoencoder's steps by f."""
    agent = _agent(algorithm="sd3", batch_size=16, autoencoder=True, ae_encoder_hidden=(8,), ae_latent_size=4,
                   ae_decoder_hidden=(8,), ae_actor_gradient=True)  # fmt: skip
    from atsd3_jax.agents.sd3.learner import make_learner

    learner = make_learner(OBS, ACT, agent, 0.0, 1.0)
    state = learner.init(jax.random.PRNGKey(0))
    assert float(state.step_log_scale) == 0.0
    update = jax.jit(learner.update)
    full, _ = update(state, filled_buffer, jax.random.PRNGKey(1))
    half, _ = update(state.replace(step_log_scale=jnp.log(jnp.float32(0.5))), filled_buffer, jax.random.PRNGKey(1))
    for field in ("actor_params", "critic_params", "ae_params"):
        before, after_full, after_half = (jax.tree.leaves(getattr(s, field)) for s in (state, full, half))
        for x, f, h in zip(before, after_full, after_half, strict=True):
            np.testing.assert_allclose(np.asarray(h) - np.asarray(x), 0.5 * (np.asarray(f) - np.asarray(x)),
                                       rtol=1e-3, atol=1e-7, err_msg=field)  # fmt: skip


def test_behaviour_cloning_pulls_the_actor_to_the_buffer_actions():
    """bc_warmup_updates: the actor's loss is mean(((pi(s) - a) / half range)^2) alone, and it falls
    to near 0 on a buffer whose actions are a function of the state; bc_weight adds it to TD3's -Q."""
    n = 256
    obs = jax.random.normal(jax.random.PRNGKey(5), (n, OBS))
    actions = 0.5 + 0.4 * jnp.tanh(obs[:, :ACT])  # in (0.1, 0.9): what the buffer's actor did
    data = rb.Transition(obs, actions, jnp.zeros((n,)), jnp.ones((n,)), obs)
    buffer = rb.add(rb.init(n, jax.tree.map(lambda x: x[0], data), obs_dtype=jnp.float32), data)
    agent = _agent(algorithm="td3", policy_delay=1, bc_warmup_updates=300, actor_learning_rate=3e-3, batch_size=64)
    agent = dataclasses.replace(agent, normalize_observations=False)
    learner = Learner(make_networks(OBS, ACT, agent, 0.0, 1.0), agent)
    state = learner.init(jax.random.PRNGKey(0))

    def clone_error(s):
        return float(jnp.mean(((learner.policy(s, obs) - actions) / 0.5) ** 2))

    before = clone_error(state)
    keys = jax.random.split(jax.random.PRNGKey(1), 300)
    state, logs = jax.lax.scan(lambda s, k: learner.update(s, buffer, k), state, keys)
    after = clone_error(state)
    assert after < 0.1 * before and after < 0.02, (before, after)
    # the logged actor loss is the cloning error on the minibatch, not -Q
    assert float(logs["learner/actor_loss"][-1]) == pytest.approx(after, abs=0.02)

    nets = learner.networks
    actor, critic = member(state.actor_params, 0), member(state.critic_params, 0)
    q = nets.critic.apply(critic, obs, nets.actor.apply(actor, obs))
    got = losses.actor_loss(actor, critic, obs, nets, 0.7, 0.5, actions)
    expected = -np.mean(q) / np.mean(np.abs(q)) + 0.7 * after
    np.testing.assert_allclose(float(got), expected, rtol=1e-4)
    assert float(losses.actor_loss(actor, critic, obs, nets, 0.7, 0.5, actions, True)) == pytest.approx(after, rel=1e-4)


def test_behaviour_cloning_clones_the_expert_labels_when_the_buffer_has_them():
    """With ``expert_action`` in the buffer (agent.bc_labels: reflex) the cloning term's target is the
    expert's action at each state, not the action taken there (the policy's own, once it acts)."""
    n = 256
    obs = jax.random.normal(jax.random.PRNGKey(5), (n, OBS))
    expert = 0.5 + 0.4 * jnp.tanh(obs[:, :ACT])
    taken = jax.random.uniform(jax.random.PRNGKey(6), (n, ACT))  # unrelated to the state
    data = rb.Transition(obs, taken, jnp.zeros((n,)), jnp.ones((n,)), obs, expert)
    buffer = rb.add(rb.init(n, jax.tree.map(lambda x: x[0], data), obs_dtype=jnp.float32), data)
    assert rb.memory_bytes(n, jax.tree.map(lambda x: x[0], data), jnp.float32) == 4 * n * (2 * OBS + 2 * ACT + 2)
    agent = _agent(algorithm="td3", policy_delay=1, bc_warmup_updates=300, actor_learning_rate=3e-3, batch_size=64)
    agent = dataclasses.replace(agent, normalize_observations=False)
    learner = Learner(make_networks(OBS, ACT, agent, 0.0, 1.0), agent)
    state = learner.init(jax.random.PRNGKey(0))
    keys = jax.random.split(jax.random.PRNGKey(1), 300)
    state, _ = jax.lax.scan(lambda s, k: learner.update(s, buffer, k), state, keys)
    policy = learner.policy(state, obs)
    assert float(jnp.mean(((policy - expert) / 0.5) ** 2)) < 0.02
    assert float(jnp.mean(((policy - taken) / 0.5) ** 2)) > 0.1
    nstep = rb.sample_n_step(buffer, jax.random.PRNGKey(2), 8, 3, 0.99, 1)
    assert nstep.expert_action.shape == (8, ACT)


def test_the_speed_benchmark_counts_matmul_flops_inside_loops(benchmark_script):
    """``benchmarks/learner_speed.py``'s FLOP count: 2 m n k per product, times each enclosing scan's
    length (XLA's cost analysis counts a loop's body once) and a cond's costliest branch."""
    flops = benchmark_script("learner_speed").matmul_flops
    x, w, v = jnp.ones((8, 5)), jnp.ones((5, 3)), jnp.ones((3, 2))

    def body(carry, _):
        return carry + jnp.sum((x @ w) @ v), None  # 2*8*5*3 + 2*8*3*2 = 336

    def looped(x):
        total = jax.lax.scan(body, 0.0, None, length=4)[0]
        return total + jax.lax.cond(total > 0, lambda: jnp.sum(x @ w), lambda: 0.0)  # + 240

    assert flops(jax.make_jaxpr(looped)(x).jaxpr) == 4 * 336 + 240

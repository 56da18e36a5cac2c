"""Key-value attention reconstruction: weights, exact hand-built cases, gradient stopping, sampling."""

import jax
import jax.numpy as jnp
import numpy as np

from atsd3_jax.agents.sd3 import replay_buffer as rb
from atsd3_jax.agents.sd3.attention import reconstruct, sample_pairs
from atsd3_jax.agents.sd3.networks import make_networks, member
from atsd3_jax.config import AgentConfig


def _linear_score(w):
    """Q(s, u) = u . w (independent of s): scores we can set by hand."""
    return lambda obs, actions: actions @ w


def test_weights_sum_to_one_and_match_numpy():
    k = jax.random.split(jax.random.PRNGKey(0), 3)
    obs, pair_obs, pair_act = (
        jax.random.normal(k[0], (5, 4)),
        jax.random.normal(k[1], (7, 4)),
        jax.random.normal(k[2], (7, 2)),
    )
    w = jnp.array([1.5, -0.5])
    out = reconstruct(obs, pair_obs, pair_act, _linear_score(w), temperature=0.7)
    np.testing.assert_allclose(np.asarray(out.weights.sum(-1)), 1.0, rtol=1e-6)
    q = np.asarray(pair_act @ w) / 0.7
    expected_w = np.exp(q - q.max()) / np.exp(q - q.max()).sum()
    np.testing.assert_allclose(np.asarray(out.weights), np.broadcast_to(expected_w, (5, 7)), rtol=1e-5)
    np.testing.assert_allclose(np.asarray(out.obs), np.asarray(obs) + expected_w @ np.asarray(pair_obs), rtol=1e-5)


def test_dominant_pair_gives_s_plus_s_j_and_high_temperature_the_mean():
    obs = jnp.array([[1.0, 2.0, 3.0], [0.0, -1.0, 5.0]])
    pair_obs = jnp.array([[10.0, 0.0, 0.0], [0.0, 20.0, 0.0], [0.0, 0.0, 30.0]])
    pair_act = jnp.array([[0.0], [100.0], [0.0]])  # pair 1's Q is 100 above the others
    out = reconstruct(obs, pair_obs, pair_act, _linear_score(jnp.array([1.0])), temperature=1.0)
    np.testing.assert_allclose(np.asarray(out.obs), np.asarray(obs) + np.array([0.0, 20.0, 0.0]), atol=1e-4)
    flat = reconstruct(obs, pair_obs, pair_act, _linear_score(jnp.array([1.0])), temperature=1e9)
    np.testing.assert_allclose(np.asarray(flat.obs), np.asarray(obs) + np.array([10.0, 20.0, 30.0]) / 3, rtol=1e-5)


def test_per_state_pairs():
    obs = jnp.zeros((2, 2))
    pair_obs = jnp.array([[[1.0, 0.0], [0.0, 1.0]], [[3.0, 0.0], [0.0, 3.0]]])  # [B, n, O]
    pair_act = jnp.array([[[50.0], [0.0]], [[0.0], [50.0]]])
    out = reconstruct(obs, pair_obs, pair_act, _linear_score(jnp.array([1.0])))
    np.testing.assert_allclose(np.asarray(out.obs), [[1.0, 0.0], [0.0, 3.0]], atol=1e-5)


def test_score_gradient_is_stopped_unless_asked():
    agent = AgentConfig(critic_hidden=(8,), actor_hidden=(8,))
    nets = make_networks(3, 2, agent, 0.0, 1.0)
    _, critic_params = nets.init(jax.random.PRNGKey(0))
    k = jax.random.split(jax.random.PRNGKey(1), 3)
    obs, pair_obs, pair_act = (
        jax.random.normal(k[0], (4, 3)),
        jax.random.normal(k[1], (5, 3)),
        jax.random.uniform(k[2], (5, 2)),
    )

    def loss(params, stop):
        score = lambda s, u: nets.critic.apply(member(params, 0), s[:, None, :], u)  # noqa: E731
        return jnp.sum(reconstruct(obs, pair_obs, pair_act, score, 0.5, stop).obs ** 2)

    stopped = jax.grad(loss)(critic_params, True)
    assert all(float(jnp.abs(g).max()) == 0.0 for g in jax.tree.leaves(stopped))
    flowing = jax.grad(loss)(critic_params, False)
    assert any(float(jnp.abs(g).max()) > 0.0 for g in jax.tree.leaves(flowing))
    # the gradient to the query state itself still flows through s'' = s + s'
    g_obs = jax.grad(lambda o: jnp.sum(reconstruct(o, pair_obs, pair_act, lambda s, u: u @ jnp.ones(2)).obs))(obs)
    np.testing.assert_allclose(np.asarray(g_obs), 1.0)


def test_sample_pairs_shapes_and_source():
    n = 20
    data = rb.Transition(
        jnp.arange(n * 3, dtype=jnp.float32).reshape(n, 3), jnp.arange(n * 2, dtype=jnp.float32).reshape(n, 2) / 100,
        jnp.zeros(n), jnp.ones(n), jnp.zeros((n, 3)),
    )  # fmt: skip
    buf = rb.add(rb.init(32, jax.tree.map(lambda x: x[0], data)), data)
    s, u = sample_pairs(buf, jax.random.PRNGKey(0), 10)
    assert s.shape == (10, 3) and u.shape == (10, 2) and s.dtype == jnp.float32
    rows = np.asarray(s[:, 0]) / 3
    assert rows.max() < n and np.allclose(np.asarray(u[:, 0]) * 100 / 2, rows)  # pairs are (s_j, u_j) of one row
    s, u = sample_pairs(buf, jax.random.PRNGKey(1), 10, batch_size=4)
    assert s.shape == (4, 10, 3) and u.shape == (4, 10, 2)

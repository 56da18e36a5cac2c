"""Actor and critic networks and their stacked ensembles."""

import jax
import jax.numpy as jnp
import numpy as np

from atsd3_jax.agents.sd3.networks import Actor, Critic, make_networks, member
from atsd3_jax.config import AgentConfig


def test_actor_maps_to_the_action_bounds():
    actor = Actor(action_size=22)
    obs = jax.random.normal(jax.random.PRNGKey(0), (5, 339)) * 10
    params = actor.init(jax.random.PRNGKey(1), obs)
    a = actor.apply(params, obs)
    assert a.shape == (5, 22) and float(a.min()) >= 0.0 and float(a.max()) <= 1.0
    sizes = [p.shape for p in jax.tree.leaves(params)]
    assert (339, 256) in sizes and (256, 128) in sizes and (128, 64) in sizes and (64, 22) in sizes
    ln = Actor(action_size=22, layer_norm=True).init(jax.random.PRNGKey(1), obs)
    assert any("LayerNorm" in k for k in ln["params"]["MLP_0"])
    wide = Actor(action_size=1, hidden=(8,), low=-2.0, high=2.0)
    out = wide.apply(wide.init(jax.random.PRNGKey(2), obs), obs * 100)
    assert float(out.min()) >= -2.0 and float(out.max()) <= 2.0 and float(out.min()) < 0 < float(out.max())


def test_table2_sizes_and_independent_members():
    nets = make_networks(339, 22, AgentConfig(), 0.0, 1.0)
    actor_params, critic_params = nets.init(jax.random.PRNGKey(0))
    assert all(x.shape[0] == 2 for x in jax.tree.leaves((actor_params, critic_params)))
    shapes = {x.shape[1:] for x in jax.tree.leaves(critic_params)}
    assert {(361, 256), (256, 128), (128, 64), (64, 1)} <= shapes  # first layer on concat(obs, action)
    obs, act = jnp.ones((4, 339)), jnp.full((4, 22), 0.5)
    q = nets.critics(critic_params, obs, act)
    assert q.shape == (2, 4) and not np.allclose(np.asarray(q[0]), np.asarray(q[1]))
    single = Critic(339, 22).apply(member(critic_params, 0), obs, act)
    np.testing.assert_allclose(np.asarray(single), np.asarray(q[0]), rtol=1e-5, atol=1e-6)
    assert nets.actors(actor_params, obs).shape == (2, 4, 22)
    many = nets.critics_many_actions(critic_params, obs, jnp.stack([act] * 3, axis=1))  # K = 3 copies
    np.testing.assert_allclose(np.asarray(many), np.repeat(np.asarray(q)[..., None], 3, -1), rtol=1e-5, atol=1e-6)


def test_variant_sizes():
    for algorithm, actors, critics in (("sd3", 2, 2), ("td3", 1, 2), ("ddpg", 1, 1)):
        nets = make_networks(3, 1, AgentConfig(algorithm=algorithm, actor_hidden=(4,), critic_hidden=(4,)), -2, 2)
        a, c = nets.init(jax.random.PRNGKey(0))
        assert jax.tree.leaves(a)[0].shape[0] == actors and jax.tree.leaves(c)[0].shape[0] == critics

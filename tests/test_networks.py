"""Actor and critic networks and their ensembles."""

import jax
import jax.numpy as jnp
import numpy as np

from atsd3_jax.networks import Actor, Critic, ensemble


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


def test_critic_ensemble_has_independent_members():
    critics = ensemble(Critic, 2)()
    obs, act = jnp.ones((4, 339)), jnp.full((4, 22), 0.5)
    params = critics.init(jax.random.PRNGKey(0), obs, act)
    assert all(x.shape[0] == 2 for x in jax.tree.leaves(params))
    q = critics.apply(params, obs, act)
    assert q.shape == (2, 4)
    assert not np.allclose(np.asarray(q[0]), np.asarray(q[1]))
    # member 0 of the ensemble is the plain critic with member 0's parameters
    single = Critic().apply(jax.tree.map(lambda x: x[0], params), obs, act)
    np.testing.assert_allclose(np.asarray(single), np.asarray(q[0]), rtol=1e-5, atol=1e-6)


def test_actor_ensemble_with_per_member_inputs():
    actors = ensemble(Actor, 2, in_axes=0)(action_size=3)
    obs = jnp.stack([jnp.zeros((4, 6)), jnp.ones((4, 6))])
    params = actors.init(jax.random.PRNGKey(0), obs)
    assert actors.apply(params, obs).shape == (2, 4, 3)

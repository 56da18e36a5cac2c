"""The pure ring replay buffer: wrap-around, uniform sampling, memory, vmap over seeds."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from atsd3_jax import replay_buffer as rb


def _example(obs_size=3, act_size=2):
    return rb.Transition(jnp.zeros(obs_size), jnp.zeros(act_size), jnp.zeros(()), jnp.ones(()), jnp.zeros(obs_size))


def _batch(start, n, obs_size=3):
    v = start + jnp.arange(n, dtype=jnp.float32)
    return rb.Transition(
        jnp.tile(v[:, None], (1, obs_size)),
        jnp.zeros((n, 2)),
        v,
        jnp.ones(n),
        jnp.tile(v[:, None] + 0.5, (1, obs_size)),
    )


def test_wrap_around_overwrites_the_oldest():
    state = rb.init(5, _example())
    state = rb.add(state, _batch(0, 3))
    assert int(state.size) == 3 and int(state.insert_index) == 3
    state = rb.add(state, _batch(3, 4))  # items 0..6, capacity 5: 0 and 1 are gone
    assert int(state.size) == 5 and int(state.insert_index) == 2
    assert sorted(np.asarray(state.data.reward).tolist()) == [2.0, 3.0, 4.0, 5.0, 6.0]
    assert np.asarray(state.data.reward).tolist() == [5.0, 6.0, 2.0, 3.0, 4.0]
    with pytest.raises(ValueError, match="cannot add 6 transitions"):
        rb.add(state, _batch(0, 6))
    with pytest.raises(ValueError, match="capacity must be >= 1"):
        rb.init(0, _example())


def test_sampling_is_uniform_over_what_is_stored():
    state = rb.add(rb.init(100, _example()), _batch(0, 40))
    batch = jax.jit(rb.sample, static_argnums=2)(state, jax.random.PRNGKey(0), 40_000)
    values = np.asarray(batch.reward)
    assert values.min() >= 0 and values.max() <= 39
    counts = np.bincount(values.astype(int), minlength=40)
    assert counts.min() > 0.85 * 1000 and counts.max() < 1.15 * 1000
    np.testing.assert_allclose(np.asarray(batch.next_obs[:, 0]), values + 0.5, atol=1e-2)  # pairs stay together
    assert bool(rb.can_sample(state, 40)) and not bool(rb.can_sample(state, 41))


def test_compact_storage_and_memory():
    example = _example(339, 22)
    state = rb.init(10, example)
    assert state.data.obs.dtype == jnp.float16 and state.data.action.dtype == jnp.float32
    bytes_5e6 = rb.memory_bytes(5_000_000, example)
    assert bytes_5e6 == 5_000_000 * (2 * 339 * 2 + 22 * 4 + 4 + 4)
    assert bytes_5e6 < 8e9 < rb.memory_bytes(5_000_000, example, obs_dtype=jnp.float32)
    obs = jnp.asarray(np.random.default_rng(0).uniform(-50, 50, (4, 339)), jnp.float32)
    state = rb.add(state, rb.Transition(obs, jnp.zeros((4, 22)), jnp.zeros(4), jnp.ones(4), obs))
    stored = np.asarray(state.data.obs[:4], np.float32)
    np.testing.assert_allclose(stored, np.asarray(obs), rtol=1e-3, atol=1e-3)


def test_vmaps_over_seeds():
    seeds = 3
    states = jax.vmap(lambda _: rb.init(8, _example()))(jnp.arange(seeds))
    batches = jax.vmap(lambda s: _batch(10 * s, 4))(jnp.arange(seeds))
    states = jax.jit(jax.vmap(rb.add))(states, batches)
    keys = jax.random.split(jax.random.PRNGKey(1), seeds)
    out = jax.jit(jax.vmap(lambda s, k: rb.sample(s, k, 16)))(states, keys)
    for s in range(seeds):
        assert set(np.asarray(out.reward[s]).tolist()) <= {10.0 * s + i for i in range(4)}
    assert np.asarray(states.size).tolist() == [4, 4, 4]

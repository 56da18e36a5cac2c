"""The pure ring replay buffer: wrap-around, uniform sampling, memory, vmap over seeds."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from atsd3_jax.agents.sd3 import replay_buffer as rb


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


def _episodes_buffer(capacity, steps, ends, terminal, envs=2):
    """``envs`` envs stepped ``steps`` times into a buffer: env e's state at step t is 100 e + t
    (obs), reward t + 10 e; at the steps in ``ends`` env 0's episode ends (terminal if in
    ``terminal``) and its next state is a fresh one (-1 - t)."""
    buf = rb.init(capacity, rb.Transition(jnp.zeros(1), jnp.zeros(1), jnp.zeros(()), jnp.ones(()), jnp.zeros(1)),
                  obs_dtype=jnp.float32)  # fmt: skip
    state = np.array([100.0 * e for e in range(envs)])
    for t in range(steps):
        last = state + 1
        nxt = last.copy()
        discount = np.ones(envs)
        if t in ends:
            nxt[0] = -1.0 - t  # auto-reset: the next obs is a new episode's, last_obs the old one's
            discount[0] = 0.0 if t in terminal else 1.0
        batch = rb.Transition(state[:, None], np.zeros((envs, 1)), t + 10.0 * np.arange(envs), discount, last[:, None])
        buf = rb.add(buf, jax.tree.map(jnp.asarray, batch))
        state = nxt
    return buf


def _reference(buf, start, n, gamma, stride):
    data = jax.tree.map(np.asarray, buf.data)
    cap, newest = len(data.obs), (int(buf.insert_index) - 1) % len(data.obs)
    total, k, i = 0.0, 0, start
    while True:
        total += gamma**k * data.reward[i]
        nxt = (i + stride) % cap
        newest_of_its_env = (newest - i) % cap < stride  # the env's next transition is not written yet
        ended = data.discount[i] == 0 or data.next_obs[i, 0] != data.obs[nxt, 0]
        if k == n - 1 or newest_of_its_env or ended:
            return total, gamma**k * data.discount[i], data.next_obs[i, 0]
        i, k = nxt, k + 1


@pytest.mark.parametrize("capacity", [40, 16])  # 16: full and wrapped (the oldest overwritten)
def test_n_step_returns_stop_at_episode_ends_and_at_the_newest(capacity):
    buf = _episodes_buffer(capacity, steps=20, ends={4, 9, 17}, terminal={4, 17})
    n, gamma = 3, 0.9
    out = rb.sample_n_step(buf, jax.random.PRNGKey(0), 256, n, gamma, stride=2)
    starts = np.asarray(jax.random.randint(jax.random.PRNGKey(0), (256,), 0, jnp.maximum(buf.size, 1)))
    obs = np.asarray(buf.data.obs)[starts, 0]
    np.testing.assert_array_equal(np.asarray(out.obs)[:, 0], obs)
    for b, start in enumerate(starts):
        reward, discount, next_obs = _reference(buf, int(start), n, gamma, 2)
        assert float(out.reward[b]) == pytest.approx(reward, rel=1e-6)
        assert float(out.discount[b]) == pytest.approx(discount, rel=1e-6)
        assert float(out.next_obs[b, 0]) == next_obs
    cut = {float(x) for x, d in zip(np.asarray(out.reward), np.asarray(out.discount), strict=True) if d == 0}
    assert cut  # some samples end at the terminal step, with no bootstrap
    one = rb.sample_n_step(buf, jax.random.PRNGKey(0), 256, 1, gamma, stride=2)
    plain = rb.sample(buf, jax.random.PRNGKey(0), 256)
    for a, b in zip(jax.tree.leaves(one), jax.tree.leaves(plain), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b))  # n = 1 is the 1-step transition

"""Env wrappers: frame skip (``ActionRepeatWrapper``) on the pendulum and on a scripted env; the
auto-reset with pooled starts."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
from envs.mjx_env import MjxEnv, State
from envs.wrappers import ActionRepeatWrapper, AutoResetWrapper, VmapWrapper, with_starts, without_starts


def test_action_repeat_equals_that_many_steps_of_the_env():
    env = envs.load("pendulum")
    repeated = ActionRepeatWrapper(env, 3)
    assert repeated.dt == pytest.approx(3 * env.dt) and repeated.episode_steps == -(-env.episode_steps // 3)
    state = env.reset(jax.random.PRNGKey(0))
    action = jnp.array([0.7])
    manual, rewards = state, []
    for _ in range(3):
        manual = env.step(manual, action)
        rewards.append(float(manual.reward))
    out = jax.jit(repeated.step)(state, action)
    np.testing.assert_allclose(np.asarray(out.obs), np.asarray(manual.obs), rtol=1e-6, atol=1e-6)
    assert float(out.reward) == pytest.approx(sum(rewards), rel=1e-5)


class _Falls(MjxEnv):
    """Scripted: obs counts steps, reward 1 per step, done at step 2 (reward/alive as a term)."""

    def reset(self, rng):
        zero = jnp.zeros(())
        return State(None, jnp.zeros(1), zero, zero, {"reward/alive": zero, "height": zero}, {})

    def step(self, state, action):
        count = state.obs + 1
        done = (count[0] >= 2).astype(jnp.float32)
        one = jnp.ones(())
        return State(None, count, one, done, {"reward/alive": one, "height": count[0]}, {})

    action_size = 1
    observation_size = 1
    mj_model = mjx_model = None


def test_action_repeat_stops_at_the_end_of_an_episode():
    out = ActionRepeatWrapper(_Falls(), 4).step(_Falls().reset(None), jnp.zeros(1))
    assert float(out.obs[0]) == 2 and float(out.done) == 1  # held where the env ended
    assert float(out.reward) == 2 and float(out.metrics["reward/alive"]) == 2  # rewards and terms add up
    assert float(out.metrics["height"]) == 2  # other metrics: the last live step's
    with pytest.raises(ValueError, match="action repeat"):
        ActionRepeatWrapper(_Falls(), 0)


def test_action_repeat_under_the_training_auto_reset():
    """The trainer's stack (``AutoResetWrapper`` over ``ActionRepeatWrapper``): the repeated step
    gets its state without the auto-reset's info and metrics, and steps as it does alone."""
    repeated = ActionRepeatWrapper(envs.load("pendulum"), 3)
    env = AutoResetWrapper(repeated)
    state = env.reset(jax.random.PRNGKey(0))
    action = jnp.array([0.7])
    out = jax.jit(env.step)(state, action)
    alone = jax.jit(repeated.step)(repeated.reset(jax.random.PRNGKey(0)), action)
    np.testing.assert_allclose(np.asarray(out.obs), np.asarray(alone.obs), rtol=1e-6, atol=1e-6)
    assert float(out.info["episode_length"]) == 1 and float(out.metrics["unstable_resets"]) == 0


def test_a_pooled_auto_reset_restarts_from_the_start_it_was_given():
    """``pooled_starts``: an env that ends takes the state in ``info["next_start"]`` (not a reset of
    its own), keeps the start for a later end, and counts its episode as the in-step reset does; the
    other envs of the batch step on. Without a start it names what is missing."""
    inner = envs.load("pendulum", {"episode_steps": 2})
    pooled, fresh = (VmapWrapper(AutoResetWrapper(inner, pooled_starts=p)) for p in (True, False))
    keys = jax.random.split(jax.random.PRNGKey(0), 2)
    state = pooled.reset(keys)
    np.testing.assert_array_equal(state.obs, fresh.reset(keys).obs)  # the reset itself is the same
    starts = jax.vmap(inner.reset)(jax.random.split(jax.random.PRNGKey(7), 2))
    actions = jnp.full((2, 1), 0.5)
    step = jax.jit(lambda s, st: pooled.step(with_starts(s, st), actions))
    one = step(state, starts)
    assert np.all(np.asarray(one.done) == 0)
    two = step(without_starts(one), starts)  # the episodes end (truncation at 2 steps) ...
    np.testing.assert_array_equal(two.done, [1, 1])
    np.testing.assert_array_equal(two.obs, starts.obs)  # ... and restart from the starts
    np.testing.assert_array_equal(two.info["finished_length"], [2, 2])
    np.testing.assert_array_equal(two.info["episode_length"], [0, 0])
    jax.tree.map(np.testing.assert_array_equal, two.info["next_start"], starts)  # kept for a later end
    with pytest.raises(KeyError, match="next_start"):
        pooled.step(state, actions)


def test_is_stable_names_an_exploded_or_non_finite_state_single_and_batched():
    from typing import NamedTuple

    from envs.wrappers import MAX_QVEL, is_stable

    class Data(NamedTuple):
        qpos: jax.Array
        qvel: jax.Array

    def state(qvel, obs=0.0, reward=0.0):
        zero = jnp.zeros(())
        return State(Data(jnp.zeros(3), jnp.full(3, qvel)), jnp.full(2, obs), jnp.asarray(reward), zero, {}, {})

    assert bool(is_stable(state(1.0)))
    assert not bool(is_stable(state(2 * MAX_QVEL)))  # finite, but exploded
    assert not bool(is_stable(state(1.0, obs=jnp.nan)))
    assert not bool(is_stable(state(1.0, reward=jnp.inf)))
    batch = jax.tree.map(lambda *x: jnp.stack(x), state(1.0), state(-2 * MAX_QVEL), state(0.0, obs=jnp.nan))
    np.testing.assert_array_equal(np.asarray(is_stable(batch)), [True, False, False])

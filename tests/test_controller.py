"""A run's whole controller on the bare env (``atsd3_jax.agents.controller``): rolling the bare env with it
is rolling the run's own env (reflex layer, action repeat) with the learned policy, step for step.

The env here is a stand-in whose observations follow osim-rl's recorded walk and move with every
action it receives, so any difference in what reaches the env shows in every later step; the
layers are the ones ``policy_env`` builds for each config."""

import copy
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from stand_in_env import StandInEnv

from atsd3_jax.agents.controller import layers, whole_controller
from atsd3_jax.agents.policy import Policy
from atsd3_jax.config import load_config
from envs.mjx_env import State
from envs.wrappers import ActionRepeatWrapper

ROOT = Path(__file__).resolve().parents[1]
PLANAR = ROOT / "configs" / "reflex_planar.yaml"
RECORDED = np.load(ROOT / "tests" / "data" / "reflex_reference.npz")["planar_params_2D/obs"][:80]
RESIDUAL = {"agent.algorithm": "td3", "agent.base_controller": "reflex", "agent.base_params": "params_2D"}
CASES = {
    "excitations, action repeat 3": {**RESIDUAL, "agent.action_repeat": 3},
    "reflex parameters": {**RESIDUAL, "agent.residual_space": "reflex_params", "agent.residual_scale": 0.05},
    "exoskeleton, the human adapting": {**RESIDUAL, "env.exo": "ankle", "agent.exo_human_residual": True,
                                        "agent.residual_scale": 0.05},
}  # fmt: skip


class _Moving(StandInEnv):
    """A stand-in env: observation t is the recorded one plus a trace of every action received."""

    def __init__(self, action_size: int, exo_size: int):
        self._action_size, self.exo_size = action_size, exo_size

    def reset(self, rng):
        metrics, info = {"received": jnp.zeros(self._action_size)}, {"t": jnp.zeros((), jnp.int32)}
        return State(None, jnp.asarray(RECORDED[0]), jnp.zeros(()), jnp.zeros(()), metrics, info)

    def step(self, state, action):
        t = state.info["t"] + 1
        trace = jnp.zeros(RECORDED.shape[1]).at[242:264].set(0.01 * jnp.resize(action, 22))
        obs = jnp.asarray(RECORDED)[t] + trace
        return state.replace(obs=obs, info={**state.info, "t": t}, metrics={**state.metrics, "received": action})


def _learned(config, action_size: int) -> Policy:
    """A residual policy with attention-like pairs: a fixed linear map of the observation and of
    the pairs drawn for the step, so a wrong pairs key or step index changes the actions."""
    weights = jax.random.normal(jax.random.PRNGKey(1), (RECORDED.shape[1], action_size)) * 0.05
    pool = jnp.arange(8.0)

    def apply(params, obs, pairs):
        return jnp.tanh(obs @ params + pairs.mean(axis=1, keepdims=True))

    def sampler(pool, key, batch):
        return jax.random.choice(key, pool, (batch, 4))

    return Policy(config, weights, apply, pool, sampler)


@pytest.mark.parametrize("case", list(CASES))
def test_the_whole_controller_on_the_bare_env_is_the_policy_in_the_run_env(case):
    config = load_config(PLANAR, CASES[case])
    repeat, layer = layers(config)
    assert layer is not None and repeat == config.agent.action_repeat
    bare = _Moving(layer.env.action_size, getattr(layer.env, "exo_size", 0))
    wrapped_layer = copy.copy(layer)
    wrapped_layer.env = bare
    wrapped = ActionRepeatWrapper(wrapped_layer, repeat) if repeat > 1 else wrapped_layer
    learned = _learned(config, layer.action_size)
    steps = (len(RECORDED) - 1) // repeat

    def run_env(_):  # as atsd3 evaluate acts in the run's env (seed 0): a batch of envs
        state = jax.vmap(wrapped.reset)(jax.random.PRNGKey(0)[None])

        def one(state, t):
            pairs = learned.sampler(learned.pool, jax.random.fold_in(jax.random.PRNGKey(0), t), 1)
            state = jax.vmap(wrapped.step)(state, learned.apply(learned.params, state.obs, pairs))
            return state, state.obs[0]

        return jax.lax.scan(one, state, jnp.arange(steps))[1]

    whole = whole_controller(learned)
    assert whole.stateful and whole.bare_env

    def run_bare(_):
        state, carry = bare.reset(jax.random.PRNGKey(0)), whole.init_carry(whole.params, 1)

        def one(carry_state, _):
            carry, state = carry_state
            carry, action = whole.step_fn(whole.params, carry, state.obs[None])
            state = bare.step(state, action[0])
            return (carry, state), (state.obs, state.metrics["received"])

        return jax.lax.scan(one, (carry, state), None, length=steps * repeat)[1]

    in_run_env = np.asarray(jax.jit(run_env)(0))
    obs, received = (np.asarray(x) for x in jax.jit(run_bare)(0))
    if repeat == 1:
        np.testing.assert_array_equal(obs, in_run_env)
    else:  # the held action's program fuses differently: single excitations 1 ulp apart (measured 1.4e-9)
        np.testing.assert_allclose(obs[repeat - 1 :: repeat], in_run_env, rtol=1e-6, atol=1e-8)
    assert received.shape[1] == layer.env.action_size and np.ptp(received, axis=0).max() > 0.1


def test_a_policy_without_layers_is_its_own_whole_controller():
    config = load_config(PLANAR, {"agent.algorithm": "td3"})
    learned = _learned(config, 22)
    assert whole_controller(learned) is learned


@pytest.mark.extended
def test_the_shipped_modulation_records_whole_controller_walks_as_its_policy_did(tmp_path):
    """On the leg itself: the gait-adjustment record (AT_SD3 with attention on the reflex
    parameters) rolled as a whole controller on the bare env gives its 16 x 10 s evaluation in
    its own env, every recorded array bit for bit (measured 2026-12-21: 13 of 16 alive at 10 s)."""
    import shutil

    from atsd3_jax.analysis.evaluation import record_rollout
    from atsd3_jax.training.run import load_policy

    run = tmp_path / "modulation"
    shutil.copytree(ROOT / "benchmarks" / "results" / "gait_adjust" / "modulation", run)
    in_run_env = record_rollout(load_policy(run, whole=False), 16, 10.0)
    whole = record_rollout(load_policy(run), 16, 10.0)
    for key, value in in_run_env.items():
        np.testing.assert_array_equal(whole[key], value, err_msg=key)

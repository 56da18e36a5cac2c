"""Gait adjustment over the reflex walker (``agent.base_controller: reflex``): the env under the
reflex controller, the zero-residual start, the corrections' bounds, training and config errors;
and the reflex walker's transitions as prior data (``train.warmup_actions: reflex``) with
behaviour cloning."""

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from stand_in_env import StandInEnv

from atsd3_jax.agents import reflex
from atsd3_jax.agents.residual import ReflexPriorWrapper, ReflexResidualWrapper, policy_env
from atsd3_jax.agents.sd3.train import Trainer
from atsd3_jax.analysis import gait
from atsd3_jax.config import load_config, make_config
from envs.gait_reward import load_normative
from envs.mjx_env import State

ROOT = Path(__file__).resolve().parents[1]
PLANAR = ROOT / "configs" / "reflex_planar.yaml"
# the planar walk's env (configs/reflex_planar.yaml) with a small TD3 as the residual policy
RESIDUAL = {
    "agent.algorithm": "td3", "agent.base_controller": "reflex", "agent.base_params": "params_2D",
    "agent.actor_hidden": [32, 32], "agent.critic_hidden": [32, 32], "agent.batch_size": 32,
    "train.num_envs": 4, "train.steps_per_chunk": 20, "train.total_env_steps": 160, "train.replay_ratio": 0.25,
    "train.warmup_transitions": 40, "train.buffer_capacity": 1000, "train.eval_envs": 1, "train.eval_max_steps": 1000,
}  # fmt: skip  # 10 s evaluations: the zero-residual walk's and the training run's programs are the same


class _Recorder(StandInEnv):
    """A stand-in env: a fixed 339-d observation; each step's action is returned in metrics."""

    def __init__(self, obs):
        self._obs = jnp.asarray(obs, jnp.float32)

    def reset(self, rng):
        return State(None, self._obs, jnp.zeros(()), jnp.zeros(()), {"received": jnp.zeros(22)}, {})

    def step(self, state, action):
        return state.replace(metrics={"received": action})


def test_excitations_are_the_reflex_plus_the_bounded_correction():
    obs = np.load(ROOT / "tests" / "data" / "reflex_reference.npz")["planar_params_2D/obs"][100]
    controller, params = reflex.ReflexController("2d"), reflex.load_params("params_2D")
    env = ReflexResidualWrapper(_Recorder(obs), controller, params, 0.2)
    assert (env.action_low, env.action_high) == (-0.2, 0.2)
    state = env.reset(jax.random.PRNGKey(0))
    _, base = controller.step(controller.init(params), jnp.asarray(obs))
    action = jnp.linspace(-1.0, 1.0, 22)  # beyond the bounds at both ends
    nxt = env.step(state, action)
    expected = np.clip(np.asarray(base) + np.clip(np.asarray(action), -0.2, 0.2), 0.0, 1.0)
    np.testing.assert_allclose(np.asarray(nxt.metrics["received"]), expected, atol=1e-6)
    assert float(nxt.metrics["residual/abs_mean"]) == pytest.approx(np.abs(np.clip(action, -0.2, 0.2)).mean())
    carried, _ = controller.step(controller.init(params), jnp.asarray(obs))
    for a, b in zip(jax.tree.leaves(nxt.info["reflex"]), jax.tree.leaves(carried), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))  # the reflex state moves with the step


def test_reflex_modulation_steps_the_reflex_with_its_parameters_offset():
    """agent.residual_space=reflex_params: each action, clipped to +/-scale, offsets the reflex
    parameters for that step; the excitations are the reflex controller's with those parameters,
    and the reflex state keeps its base parameters for the next step."""
    from atsd3_jax.agents.residual import ReflexModulationWrapper

    obs = np.load(ROOT / "tests" / "data" / "reflex_reference.npz")["planar_params_2D/obs"][100]
    controller, params = reflex.ReflexController("2d"), reflex.load_params("params_2D")
    env = ReflexModulationWrapper(_Recorder(obs), controller, params, 0.05)
    assert env.action_size == 37 and (env.action_low, env.action_high) == (-0.05, 0.05)
    state = env.reset(jax.random.PRNGKey(0))
    action = jnp.linspace(-0.1, 0.1, 37)  # beyond the bounds at both ends
    nxt = env.step(state, action)
    offset = np.clip(np.asarray(action), -0.05, 0.05)
    modulated, expected = controller.step(controller.init(params + offset), jnp.asarray(obs))
    np.testing.assert_allclose(np.asarray(nxt.metrics["received"]), np.asarray(expected), atol=1e-6)
    _, unmodulated = controller.step(controller.init(params), jnp.asarray(obs))
    assert np.abs(np.asarray(expected) - np.asarray(unmodulated)).max() > 1e-3  # the offsets act
    np.testing.assert_array_equal(np.asarray(nxt.info["reflex"].control), np.asarray(controller.init(params).control))
    np.testing.assert_array_equal(np.asarray(nxt.info["reflex"].phase), np.asarray(modulated.phase))
    assert float(nxt.metrics["residual/abs_mean"]) == pytest.approx(np.abs(offset).mean())
    config = load_config(PLANAR, {**RESIDUAL, "agent.residual_space": "reflex_params", "agent.residual_scale": 0.05})
    assert policy_env(config).action_size == 37


def test_wide_reflex_parameters_take_larger_offsets():
    """agent.residual_wide_params: the named parameters' offsets reach residual_wide_scale (the
    clipped action x wide / scale), the others residual_scale; both legs' copies with per-leg sets."""
    from atsd3_jax.agents.residual import ReflexModulationWrapper

    obs = np.load(ROOT / "tests" / "data" / "reflex_reference.npz")["planar_params_2D/obs"][100]
    controller, params = reflex.ReflexController("2d"), reflex.load_params("params_2D")
    wide = ("knee_tgt", "ankle_tgt")
    env = ReflexModulationWrapper(_Recorder(obs), controller, params, 0.05, wide, 0.5)
    assert (env.action_low, env.action_high) == (-0.05, 0.05)  # the policy's own bounds are unchanged
    action = jnp.full(37, 0.1)  # beyond the bound: clipped to 0.05, then x 10 on the wide two
    nxt = env.step(env.reset(jax.random.PRNGKey(0)), action)
    offset = np.full(37, 0.05)
    offset[[reflex.PARAMS_INDEX[name] for name in wide]] = 0.5
    _, expected = controller.step(controller.init(params + offset), jnp.asarray(obs))
    np.testing.assert_allclose(np.asarray(nxt.metrics["received"]), np.asarray(expected), atol=1e-6)
    assert float(nxt.metrics["residual/abs_mean"]) == pytest.approx(offset.mean())
    per_leg = ReflexModulationWrapper(_Recorder(obs), controller, np.concatenate([params, params]), 0.05, wide, 0.5)
    assert sorted(np.flatnonzero(per_leg.offset_gain != 1).tolist()) == sorted(
        [reflex.PARAMS_INDEX[name] + leg * 37 for name in wide for leg in (0, 1)]
    )
    widened = {"agent.residual_space": "reflex_params", "agent.residual_scale": 0.05,
               "agent.residual_wide_params": list(wide), "agent.residual_wide_scale": 0.5}  # fmt: skip
    config = load_config(PLANAR, {**RESIDUAL, **widened})
    np.testing.assert_array_equal(policy_env(config).offset_gain, env.offset_gain)


def test_zero_residual_walks_the_reflex_gait():
    """At the start the policy is the reflex walker: the actor's last layer is 0, and the planar
    walk under it equals the reflex controller's own walk (10 s, every step)."""
    from atsd3_jax.agents.cmaes.checkpoint import reflex_policy
    from atsd3_jax.agents.sd3.learner import make_learner
    from atsd3_jax.analysis.evaluation import record_rollout
    from atsd3_jax.training.run import Policy

    config = load_config(PLANAR, RESIDUAL)
    env = policy_env(config)
    learner = make_learner(env.observation_size, env.action_size, config.agent, env.action_low, env.action_high)
    state = learner.init(jax.random.PRNGKey(0))
    obs = jax.random.normal(jax.random.PRNGKey(1), (5, env.observation_size))
    assert np.array_equal(np.asarray(learner.policy(state, obs)), np.zeros((5, 22), np.float32))
    residual = record_rollout(Policy(config, state, jax.jit(learner.policy)), episodes=1, seconds=10.0)
    reflex_only = record_rollout(reflex_policy(load_config(PLANAR), reflex.load_params("params_2D")),
                                 episodes=1, seconds=10.0)  # fmt: skip
    assert residual["alive"].all()
    # the same computation up to XLA's float32 fusion, whose rounding the contacts amplify
    # (measured: 0.4 mm apart after 0.6 s, 7.5 mm after 10 s and 13 m)
    np.testing.assert_allclose(residual["activation"][:20], reflex_only["activation"][:20], atol=1e-4)
    np.testing.assert_allclose(residual["pelvis_xy"][:100], reflex_only["pelvis_xy"][:100], atol=1e-3)
    np.testing.assert_allclose(residual["angles"][:100], reflex_only["angles"][:100], atol=1.0)  # degrees
    np.testing.assert_allclose(residual["pelvis_xy"][-1], reflex_only["pelvis_xy"][-1], atol=0.05)

    # the in-training evaluation records the same walk: its gait score (train.best_by: gait) is the
    # cycle RMSE that the evaluation's rollout gives, over the joints the planar leg moves
    trainer = Trainer(config)
    evaluation = trainer.evaluate(trainer.init())
    expected = gait.cycle_rmse_sd(residual["angles"], residual["contact"], residual["alive"], trainer.base_env.dt,
                                  load_normative(config.env.gait_speed), gait.moved_joints("planar"))  # fmt: skip
    assert evaluation["eval/walked"][0] == 1.0 and 0.5 < expected < 3.0
    assert evaluation["eval/gait_cycle_rmse_sd"][0] == pytest.approx(expected, abs=0.05)


def test_training_a_residual_policy(tmp_path):
    """A tiny TD3 residual run: the learner acts in [-scale, scale], the corrections are logged,
    and the run's policy loads and evaluates under the reflex controller."""
    from atsd3_jax.analysis.evaluation import evaluate_run
    from atsd3_jax.training.run import load_policy, start_run

    config = load_config(PLANAR, RESIDUAL)
    result, code = start_run(config, tmp_path / "run")
    assert code == 0
    assert result.trainer.action_low == -0.2 and result.trainer.action_high == 0.2
    record = result.history[-1]
    assert 0 < record["residual/abs_mean"] <= 0.2 and record["updates"] > 0
    policy = load_policy(tmp_path / "run")
    assert policy.config.agent.variant == "TD3+reflex"
    out = evaluate_run(tmp_path / "run", episodes=1, seconds=1.0, log=lambda *_: None)
    assert out["basics"]["falls"] == 0


def test_the_prior_wrapper_passes_actions_through_and_runs_the_reflex_alongside():
    obs = np.load(ROOT / "tests" / "data" / "reflex_reference.npz")["planar_params_2D/obs"][100]
    controller, params = reflex.ReflexController("2d"), reflex.load_params("params_2D")
    env = ReflexPriorWrapper(_Recorder(obs), controller, params)
    state = env.reset(jax.random.PRNGKey(0))
    first_state, first = controller.step(controller.init(params), jnp.asarray(obs))
    np.testing.assert_allclose(np.asarray(state.info["reflex_action"]), np.asarray(first), atol=1e-7)
    action = jnp.linspace(0.0, 1.0, 22)
    nxt = env.step(state, action)
    np.testing.assert_array_equal(np.asarray(nxt.metrics["received"]), np.asarray(action))  # unchanged
    _, second = controller.step(first_state, jnp.asarray(obs))
    np.testing.assert_allclose(np.asarray(nxt.info["reflex_action"]), np.asarray(second), atol=1e-7)


@pytest.mark.extended  # 89 s in a cold suite (2026-12-23); the reflex prior wrapper's own tests stay in CI
def test_reflex_prior_data_behaviour_cloning_and_dagger_labels(tmp_path):
    """``train.warmup_actions: reflex`` with no noise: the buffer's warm-up transitions are the
    reflex walker's closed loop (the controller replayed on the buffer's observations gives its
    actions), also while the learner already clones them (``train.learning_starts`` inside the
    warm-up); the policy acts directly in excitations and its cloning loss falls. With
    ``agent.bc_labels: reflex`` every stored state, the policy's after the warm-up included, carries
    the reflex walker's excitations for it (DAgger's labels), and they survive a checkpoint and resume."""
    from atsd3_jax.training.run import resume_run, start_run

    overrides = {
        **{k: v for k, v in RESIDUAL.items() if k not in ("agent.base_controller",)},
        "train.warmup_actions": "reflex", "train.warmup_noise": 0.0, "train.buffer_obs_dtype": "float32",
        "train.warmup_transitions": 200, "train.learning_starts": 80, "train.total_env_steps": 400,
        "train.replay_ratio": 1.0,
        "agent.bc_warmup_updates": 10_000, "agent.actor_learning_rate": 1e-3, "agent.bc_labels": "reflex",
    }  # fmt: skip
    config = load_config(PLANAR, overrides)
    result, code = start_run(config, tmp_path / "run")
    assert code == 0
    assert (result.trainer.action_low, result.trainer.action_high) == (0.0, 1.0)
    data = jax.tree.map(lambda x: np.asarray(x[0]), result.state.buffer.data)
    n, steps = config.train.num_envs, config.train.total_env_steps // config.train.num_envs
    warmup_steps = config.train.warmup_transitions // n
    controller, params = reflex.ReflexController("2d"), reflex.load_params("params_2D")
    reflex_step = jax.jit(controller.step)  # 0.1 s a step eagerly, 480 steps
    for env_index in range(n):
        ctrl = controller.init(params)
        for t in range(steps):
            i = t * n + env_index
            if t > 0 and (data.discount[i - n] == 0 or not np.array_equal(data.next_obs[i - n], data.obs[i])):
                ctrl = controller.init(params)  # the env was reset: so was its reflex walker
            ctrl, expected = reflex_step(ctrl, jnp.asarray(data.obs[i]))
            np.testing.assert_allclose(data.expert_action[i], np.asarray(expected), atol=1e-5)
            if t < warmup_steps:
                np.testing.assert_allclose(data.action[i], np.asarray(expected), atol=1e-5)
    after = slice(warmup_steps * n, steps * n)
    assert np.abs(data.action[after] - data.expert_action[after]).max() > 1e-3  # the policy acted, not the reflex
    during_warmup = [m["updates"] for m in result.history if m["env_steps"] <= config.train.warmup_transitions]
    assert during_warmup[0] == 4 and during_warmup[1] == 80, during_warmup  # from transition 80 on
    losses = [m["learner/actor_loss"] for m in result.history if m["updates"] > 0]
    assert len(losses) >= 3 and losses[-1] < losses[0], losses

    resumed, code = resume_run(tmp_path / "run", {"train.total_env_steps": 480})
    assert code == 0
    kept = jax.tree.map(lambda x: np.asarray(x[0]), resumed.state.buffer.data)
    np.testing.assert_array_equal(kept.expert_action[: steps * n], data.expert_action[: steps * n])
    assert np.abs(kept.expert_action[steps * n : 480]).max() > 0  # the new transitions are labelled too


_MODULATION = {"agent.base_controller": "reflex", "agent.residual_space": "reflex_params"}  # the planar 2d controller


@pytest.mark.parametrize(
    ("overrides", "error", "match"),
    [
        ({"agent.base_controller": "pd"}, ValueError, "agent.base_controller"),
        ({"agent.base_controller": "reflex", "agent.base_params": "no_such_set"}, ValueError, "agent.base_params"),
        ({"agent.base_controller": "reflex", "agent.base_mode": "3d"}, ValueError, "agent.base_params"),
        ({"agent.base_controller": "reflex", "agent.residual_scale": 0.0}, ValueError, "agent.residual_scale"),
        ({"agent.base_controller": "reflex", "agent.algorithm": "cmaes"}, ValueError, "agent.base_controller"),
        ({"agent.base_controller": "reflex", "env_name": "pendulum"}, ValueError, "agent.base_controller"),
        ({"train.warmup_actions": "reflex", "env_name": "pendulum"}, ValueError, "train.warmup_actions"),
        ({"train.warmup_actions": "reflex", "agent.base_controller": "reflex"}, ValueError, "train.warmup_actions"),
        ({"train.warmup_actions": "reflex", "agent.action_repeat": 4}, ValueError, "train.warmup_actions"),
        ({"train.warmup_actions": "reflex", "agent.base_params": "no_such_set"}, ValueError, "agent.base_params"),
        ({"train.warmup_actions": "reflex", "train.warmup_noise": -0.1}, ValueError, "train.warmup_noise"),
        ({"train.warmup_actions": "expert"}, ValueError, "train.warmup_actions"),
        ({"agent.base_controller": "reflex", "agent.bc_weight": 1.0}, ValueError, "agent.bc_weight"),
        ({"agent.bc_warmup_updates": -1}, ValueError, "agent.bc_warmup_updates"),
        ({"agent.bc_labels": "expert"}, ValueError, "agent.bc_labels"),
        ({"agent.bc_labels": "reflex", "agent.bc_weight": 1.0}, ValueError, "agent.bc_labels"),
        ({"agent.bc_labels": "reflex", "train.warmup_actions": "reflex"}, ValueError, "agent.bc_labels"),
        ({"train.learning_starts": -2}, ValueError, "train.learning_starts"),
        ({"agent.base_controller": "reflex", "agent.residual_space": "torques"}, ValueError, "agent.residual_space"),
        ({"agent.residual_space": "reflex_params"}, ValueError, "agent.residual_space"),  # no base controller
        ({"agent.base_controller": "reflex", "agent.residual_wide_params": ["knee_tgt"]}, ValueError, "wide_params"),
        ({**_MODULATION, "agent.residual_wide_params": ["knee_target"]}, ValueError, "agent.residual_wide_params"),
        ({**_MODULATION, "agent.residual_wide_params": ["yaw_hip_st_PG"]}, ValueError, "residual_wide_params"),
        ({**_MODULATION, "agent.residual_wide_params": ["knee_tgt", "knee_tgt"]}, ValueError, "residual_wide_params"),
        ({**_MODULATION, "agent.residual_wide_scale": 0.0}, ValueError, "agent.residual_wide_scale"),
        (
            {"agent.base_controller": "reflex", "agent.residual_space": "reflex_params", "env.exo": "ankle"},
            ValueError,
            "agent.residual_space",
        ),
    ],
)
def test_bad_base_controller_configs_are_named(overrides, error, match):
    with pytest.raises(error, match=match):
        make_config(overrides)

"""Patients and exoskeletons (issue 15): presets and config errors, the impairments acting on the
muscles (strength, activation time, delay, spasticity), the exoskeleton's torques, rate limit,
masses, power and observation, and the exo controller trained at CI size."""

from pathlib import Path
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from sizes import SMALL_AT_SD3

from atsd3_jax.config import from_dict as config_from_dict
from atsd3_jax.config import load_config, make_config, to_dict
from envs import impairment
from envs.l2m2019 import N_MUSCLES, L2M2019Env
from envs.l2m2019_config import L2M2019Config
from envs.muscles import ThelenParams, activation_step
from envs.patient_config import PATIENT_PRESETS, ExoConfig, muscle_index

ROOT = Path(__file__).resolve().parents[1]
PLANAR = {"model": "planar", "difficulty": 0}
# one patient with every impairment on distinct muscles (one compile for the env tests)
MIXED_PATIENT = {
    "name": "mixed",
    "strength": ["plantarflexors=0.4"],
    "activation_time_scale": ["HAM=2"],
    "excitation_delay": ["TA_r=3"],
    "spasticity_gain": ["VAS_l=0.8"],
    "spasticity_threshold": 0.1,
}
RIGHT_EXO = {"name": "right", "joints": ["hip", "knee", "ankle"], "side": "r"}


def test_presets_by_name_with_dotted_keys_on_top_and_saved_in_full():
    config = make_config({"env.patient": "hemiparetic_right", "env.patient.strength": ["r=0.6"], "env.exo": "ankle"})
    p, e = config.env.patient, config.env.exo
    assert p.name == "hemiparetic_right" and p.strength == ("r=0.6",)
    assert p.excitation_delay == PATIENT_PRESETS["hemiparetic_right"].excitation_delay
    assert e.joints == ("ankle",) and e.actuators == (("r", "ankle"), ("l", "ankle"))
    assert config_from_dict(to_dict(config)) == config  # a run directory's config.yaml holds the fields
    for name in ("exo_weak_plantarflexors", "exo_hip_healthy", "exo_hemiparetic_right"):
        loaded = load_config(ROOT / "configs" / f"{name}.yaml")
        assert loaded.env.exo.enabled and loaded.agent.base_controller == "reflex"
    hemi = load_config(ROOT / "configs" / "exo_hemiparetic_right.yaml").env
    assert hemi.patient.name == "hemiparetic_right" and hemi.exo.side == "r" and len(hemi.exo.actuators) == 3
    coadapt = load_config(ROOT / "configs" / "exo_hip_coadapt.yaml")
    assert coadapt.agent.algorithm == "cmaes" and coadapt.env.exo.moment_assist_gain == 0.3
    assert coadapt.es.metabolic_weight > 0 and not load_config(ROOT / "configs" / "exo_hip_coadapt.yaml",
                                                                {"env.exo": "none"}).env.exo.enabled  # fmt: skip


def test_muscle_selectors():
    assert muscle_index("r") == list(range(11)) and muscle_index("l") == list(range(11, 22))
    assert muscle_index("SOL") == [9, 20] and muscle_index("SOL_l") == [20]
    assert muscle_index("plantarflexors_r") == [8, 9]
    p = make_config({"env.patient.strength": ["r=0.5", "SOL_r=0.3"]}).env.patient
    s = p.strength_scale()
    assert s[9] == 0.3 and s[0] == 0.5 and s[11:].tolist() == [1.0] * 11  # later entries win


def test_the_exo_command_scale_bounds_the_policy():
    from atsd3_jax.agents.residual import ReflexExoWrapper, policy_env

    config = load_config(ROOT / "configs" / "exo_weak_plantarflexors.yaml", {"agent.exo_command_scale": 0.25})
    env = policy_env(config)
    assert isinstance(env, ReflexExoWrapper) and (env.action_low, env.action_high) == (-0.25, 0.25)
    assert env.action_size == 2 and env.observation_size == 341
    with pytest.raises(ValueError, match=r"agent\.exo_command_scale"):
        make_config({"agent.exo_command_scale": 0})


def test_the_adapting_humans_pull_weighs_the_excitations_and_the_exo_commands_as_their_own_set_ups():
    """With agent.exo_human_residual the residual penalty's D is the 22 corrections' mean squared
    deviation plus the exo commands' (each as in its own set-up), not their mean over all 24."""
    from atsd3_jax.agents.sd3.learner import residual_penalty_scale

    config = load_config(ROOT / "configs" / "exo_hip_healthy.yaml", {"agent.exo_human_residual": True})
    action = np.random.default_rng(0).uniform(-1, 1, (16, N_MUSCLES + 2))
    deviation = np.mean((action / np.asarray(residual_penalty_scale(N_MUSCLES + 2, config.agent))) ** 2)
    parts = np.mean(action[:, :N_MUSCLES] ** 2) + np.mean(action[:, N_MUSCLES:] ** 2)
    assert deviation == pytest.approx(parts, rel=1e-5)
    assert residual_penalty_scale(2, load_config(ROOT / "configs" / "exo_hip_healthy.yaml").agent) == 1.0


@pytest.mark.slow
def test_the_adapting_human_corrects_the_reflex_excitations_beside_the_exo_commands(patient_env):
    """agent.exo_human_residual: actions in [-1, 1] are 22 excitation corrections (x residual_scale)
    then the exo commands (x exo_command_scale), the same step as the env given their sum."""
    from atsd3_jax.agents.reflex import ReflexController, load_params
    from atsd3_jax.agents.residual import ReflexExoWrapper, policy_env

    config = load_config(ROOT / "configs" / "exo_weak_plantarflexors.yaml",
                         {"agent.exo_human_residual": True, "agent.exo_command_scale": 0.25})  # fmt: skip
    wrapped = policy_env(config)
    assert wrapped.action_size == N_MUSCLES + 2 and (wrapped.action_low, wrapped.action_high) == (-1, 1)
    with pytest.raises(ValueError, match=r"agent\.exo_human_residual"):
        make_config({"agent.exo_human_residual": True})  # no exoskeleton
    env, _, step = patient_env
    controller, params = ReflexController("2d"), load_params("params_2D_pace")
    human = ReflexExoWrapper(env, controller, params, scale=0.25, residual_scale=0.2)
    state = jax.jit(human.reset)(jax.random.PRNGKey(3))
    action = jnp.concatenate([jnp.linspace(-1.0, 1.0, N_MUSCLES), jnp.array([1.0, -1.0, 0.5])])
    moved = jax.jit(human.step)(state, action)
    _, base = controller.step(state.info["reflex"], state.obs)
    excitation = jnp.clip(base + 0.2 * action[:N_MUSCLES], 0.0, 1.0)
    plain = state.replace(info={k: v for k, v in state.info.items() if k != "reflex"},
                          metrics={k: v for k, v in state.metrics.items() if k != "residual/abs_mean"})  # fmt: skip
    direct = step(plain, jnp.concatenate([excitation, (0.25 * action[N_MUSCLES:] + 1.0) / 2.0]))
    np.testing.assert_allclose(moved.data.qpos, direct.data.qpos, atol=1e-6)
    np.testing.assert_allclose(moved.info["exo_torque"], direct.info["exo_torque"], atol=1e-5)
    assert float(moved.info["exo_torque"][0]) > 0 > float(moved.info["exo_torque"][1])
    mean_residual = 0.2 * float(jnp.mean(jnp.abs(action[:N_MUSCLES])))
    assert float(moved.metrics["residual/abs_mean"]) == pytest.approx(mean_residual)


@pytest.mark.parametrize(
    "overrides, match",
    [
        ({"env.patient.strength": ["SOL=-1"]}, r"env.patient.strength: 'SOL=-1' is outside \(0, 5\]"),
        ({"env.patient.strength": ["SOL=0"]}, r"env.patient.strength: 'SOL=0' is outside"),
        ({"env.patient.excitation_delay": ["all=21"]}, r"env.patient.excitation_delay: 'all=21' is outside \[0, 20\]"),
        ({"env.patient.excitation_delay": ["TA=1.5"]}, "is not an integer"),
        ({"env.patient.activation_time_scale": ["FOO=2"]}, "unknown muscle selector 'FOO'"),
        ({"env.patient.spasticity_gain": ["GAS"]}, "is not SELECTOR=value"),
        ({"env.patient.spasticity_threshold": -0.1}, "spasticity_threshold must be >= 0"),
        ({"env.patient": "sick"}, "unknown preset 'sick'; presets: healthy, weak_plantarflexors"),
        ({"env.exo": "elbow"}, "unknown preset 'elbow'"),
        ({"env.exo.joints": ["elbow"]}, "env.exo.joints must be distinct ones of hip, knee, ankle"),
        ({"env.exo.side": "both_legs"}, "env.exo.side must be one of"),
        ({"env.exo.mass_foot": -1}, "env.exo.mass_foot must be >= 0 kg"),
        ({"env.exo.moment_assist_gain": -0.5}, "env.exo.moment_assist_gain must be >= 0"),
        ({"env.exo.peak_torque_ankle": 0}, "env.exo.peak_torque_ankle must be > 0"),
        ({"env.w_metabolic": -1}, "w_metabolic must be >= 0"),
        ({"env.exo": "ankle", "train.warmup_actions": "reflex"}, "not 'reflex' with an exoskeleton"),
    ],
)
def test_bad_patient_and_exo_values_are_named(overrides, match):
    with pytest.raises((ValueError, KeyError), match=match):
        make_config(overrides)


def test_slowed_activation_is_the_healthy_dynamics_over_a_shorter_step():
    rng = np.random.default_rng(0)
    n = 22
    params = ThelenParams(*(np.full(n, v) for v in (1000.0, 0.1, 0.2, 0.1, 10.0, 0.033, 0.6, 4.0, 0.5, 0.3, 1.8,
                                                     0.95, 1.5, 0.01, 0.04, 0.01, 0.05, 0.01, 0.01)))  # fmt: skip
    imp = impairment.Impairment.from_config(make_config({"env.patient.activation_time_scale": ["all=2"]}).env.patient)
    slow = impairment.muscle_params(params.astype(jnp), imp, np.arange(n))
    a, u = rng.uniform(0.02, 1.0, n), rng.uniform(0.0, 1.0, n)
    np.testing.assert_allclose(
        activation_step(a, u, 0.001, slow.astype(np), np), activation_step(a, u, 0.0005, params, np), rtol=1e-6
    )


def test_delay_and_spasticity():
    delay = np.array([0, 1, 3] + [0] * 19)
    history = jnp.zeros((3, 22))
    received = []
    for t in range(1, 6):
        got, history = impairment.delayed_excitation(history, jnp.full(22, float(t)), delay)
        received.append(np.asarray(got[:3]))
    np.testing.assert_array_equal(np.stack(received), [[1, 0, 0], [2, 1, 0], [3, 2, 0], [4, 3, 1], [5, 4, 2]])
    imp = impairment.Impairment.from_config(make_config({"env.patient.spasticity_gain": ["SOL_r=0.5"]}).env.patient)
    v = jnp.zeros(22).at[9].set(1.2).at[8].set(1.2)
    out = impairment.spastic_excitation(jnp.full(22, 0.1), v, imp)
    assert float(out[9]) == pytest.approx(0.1 + 0.5 * (1.2 - 0.2)) and float(out[8]) == pytest.approx(0.1)
    assert float(impairment.spastic_excitation(jnp.full(22, 0.9), v, imp)[9]) == 1.0  # clipped


@pytest.fixture(scope="module")
def healthy_env():
    return L2M2019Env(L2M2019Config().replace(**PLANAR))


@pytest.fixture(scope="module")
def patient_env():
    """The planar leg with MIXED_PATIENT and a right-leg hip-knee-ankle exoskeleton, jitted step."""
    env = L2M2019Env(L2M2019Config().replace(**PLANAR, patient=MIXED_PATIENT, exo=RIGHT_EXO, w_step_symmetry=1.0))
    return env, jax.jit(env.reset), jax.jit(env.step)


def test_a_weak_muscle_produces_its_share_of_the_force(healthy_env, patient_env):
    """At one pose and activation, in static equilibrium, every muscle's tendon force is its strength
    x the healthy one's (the env's own muscle parameters, Thelen's laws in NumPy)."""
    import mujoco

    from envs.muscles import equilibrium_fiber_length, fiber_state

    env = patient_env[0]
    d = mujoco.MjData(healthy_env.mj_model)
    d.qpos[:] = np.asarray(healthy_env._qpos0)
    mujoco.mj_fwdPosition(healthy_env.mj_model, d)
    length, activation = d.ten_length.copy(), np.full(22, 0.3)
    forces = []
    for e in (healthy_env, env):
        p = e.physics.params.muscle.astype(np)
        fiber = equilibrium_fiber_length(length, activation, p, np)
        forces.append(fiber_state(fiber, length, activation, p, np).tendon_force[e.action_actuators])
    expected = np.where(np.isin(np.arange(22), muscle_index("plantarflexors")), 0.4, 1.0)
    assert np.all(forces[0] > 1.0)
    np.testing.assert_allclose(forces[1] / forces[0], expected, rtol=1e-4)
    tau = np.asarray(env.physics.params.muscle.deactivation_time_constant)[env.action_actuators]
    healthy_tau = np.asarray(healthy_env.physics.params.muscle.deactivation_time_constant)[env.action_actuators]
    np.testing.assert_allclose(tau / healthy_tau, np.where(np.isin(np.arange(22), muscle_index("HAM")), 2.0, 1.0))


def test_strength_assistance_restores_the_healthy_joint_moment(healthy_env, patient_env):
    """With ``strength_assist_gain`` 1 the exo torque plus the patient's muscle moment at a joint is
    the healthy leg's muscle moment there, at the same state and activations."""
    from mujoco import mjx

    from envs import exoskeleton
    from envs.muscles import equilibrium_fiber_length, fiber_state

    env = patient_env[0]
    d = mjx.fwd_position(env.mjx_model, mjx.make_data(env.mjx_model).replace(qpos=jnp.asarray(env._qpos0)))
    moment, length, activation = np.asarray(d._impl.actuator_moment), np.asarray(d.ten_length), np.full(22, 0.4)
    tension = {}
    for name, e in (("healthy", healthy_env), ("patient", env)):
        p = e.physics.params.muscle.astype(np)
        tension[name] = fiber_state(equilibrium_fiber_length(length, activation, p, np), length, activation, p, np)
    assist = np.asarray(exoskeleton.assist_torque(env.exo, moment, tension["patient"].tendon_force,
                                                    env._lost_strength))  # fmt: skip

    def muscle_moment(t):  # clinical sign, on each exo coordinate
        return env.exo.sign * (moment.T @ -t.tendon_force)[env.exo.dof]

    np.testing.assert_allclose(muscle_moment(tension["patient"]) + assist, muscle_moment(tension["healthy"]),
                               rtol=1e-4, atol=1e-3)  # fmt: skip
    ankle = env.exo.names.index("ankle_r")
    assert abs(assist[ankle]) > 1.0 and assist[env.exo.names.index("hip_r")] == pytest.approx(0.0, abs=1e-3)


def test_moment_assistance_adds_its_gain_times_the_muscles_own_moment(patient_env):
    """``moment_assist_gain`` g adds g x the muscles' own moment to the strength-restoring base, at
    every exo joint: the env's base torque at a state is g x (the muscle moment + what restores it)."""
    from envs import exoskeleton

    base = patient_env[0]
    gain = 0.5
    exo = {**RIGHT_EXO, "strength_assist_gain": 1.0, "moment_assist_gain": gain}
    env = L2M2019Env(base.config.replace(exo=ExoConfig(**exo)))
    np.testing.assert_allclose(env._assist_weight, base._lost_strength + gain)

    @jax.jit
    def at_reset_pose():
        leg = env.physics.init(jnp.asarray(env._qpos0), jnp.asarray(env._qvel0), activation=env.config.init_activation)
        forces = env.physics.observe(leg)
        return leg.data._impl.actuator_moment, forces.fiber.tendon_force, env._exo_assist(leg, forces)

    moment, tension, assist = jax.device_get(at_reset_pose())
    own = env.exo.sign * (moment.T @ -tension)[env.exo.dof]
    restoring = np.asarray(exoskeleton.assist_torque(env.exo, moment, tension, base._lost_strength))
    np.testing.assert_allclose(assist, restoring + gain * own, rtol=1e-4, atol=1e-3)
    assert np.all(np.abs(gain * own) > 0.1)  # every joint's muscles pull at the reset pose


def test_the_exoskeleton_adds_its_masses(healthy_env, patient_env):
    env = patient_env[0]
    m, h = env.mj_model, healthy_env.mj_model
    added = {name: m.body(name).mass[0] - h.body(name).mass[0] for name in ("pelvis", "femur_r", "tibia_r", "calcn_r")}
    assert added == pytest.approx({"pelvis": 3.5, "femur_r": 2.5, "tibia_r": 2.0, "calcn_r": 0.5})
    assert m.body("femur_l").mass[0] == h.body("femur_l").mass[0]  # the left leg wears nothing
    ratio = m.body("tibia_r").inertia / h.body("tibia_r").inertia
    np.testing.assert_allclose(ratio, (h.body("tibia_r").mass[0] + 2.0) / h.body("tibia_r").mass[0])
    assert env.body_weight == pytest.approx(healthy_env.body_weight + 8.5 * 9.80665, rel=1e-4)
    assert env.human_mass == pytest.approx(healthy_env.human_mass)


def test_impaired_env_with_exoskeleton_steps(patient_env):
    """Delayed TA_r, the exo torques' rate limit, peak, sign and power, the observation and metrics."""
    env, reset, step = patient_env
    assert env.action_size == N_MUSCLES + 3 and env.observation_size == 339 + 3
    ta_r = env.action_actuators[10]
    state = reset(jax.random.PRNGKey(1))
    a0 = float(state.info["muscle"].activation[ta_r])
    excitation = jnp.full(N_MUSCLES, 0.05).at[10].set(1.0)
    # command: hip full flexion, knee none, ankle full plantarflexion
    action = jnp.concatenate([excitation, jnp.array([1.0, 0.5, 0.0])])
    torques, ta = [], []
    for _ in range(10):
        state = step(state, action)
        torques.append(np.asarray(state.info["exo_torque"]))
        ta.append(float(state.info["muscle"].activation[ta_r]))
    # TA_r receives the command 3 control steps late
    assert ta[:3] == pytest.approx([a0] * 3, abs=1e-6) and ta[3] > a0 + 0.1
    torques = np.stack(torques)
    np.testing.assert_allclose(torques[:, 0], np.minimum(10.0 * np.arange(1, 11), 60.0), rtol=1e-5)  # 1000 N m/s
    np.testing.assert_allclose(torques[:, 1], 0.0, atol=1e-6)
    np.testing.assert_allclose(torques[:, 2], -np.minimum(10.0 * np.arange(1, 11), 80.0), rtol=1e-5)
    np.testing.assert_allclose(state.obs[-3:], torques[-1] / np.array([60.0, 60.0, 80.0]), rtol=1e-5)
    qvel = state.data.qvel
    hip_rate = qvel[env.mj_model.joint("hip_flexion_r").dofadr[0]]
    assert float(state.metrics["exo/power_hip_r"]) == pytest.approx(60.0 * float(hip_rate), rel=1e-4)
    assert float(state.metrics["exo/torque_ankle_r"]) == pytest.approx(-80.0, rel=1e-5)
    assert float(state.metrics["metabolic"]) > 0 and np.isfinite(float(state.reward))
    assert state.info["step_length"].shape == (2,) and float(state.metrics["reward/step_symmetry"]) <= 0
    record = env.gait_record(state)
    np.testing.assert_allclose(record["exo_torque"][0], torques[-1], rtol=1e-5)
    np.testing.assert_allclose(record["exo_torque"][1], 0.0)
    # the same steps with the exoskeleton unpowered (22 excitations): the hip flexes less
    free = reset(jax.random.PRNGKey(1))
    free_step = jax.jit(env.step)
    for _ in range(10):
        free = free_step(free, excitation)
    hip = env.mj_model.joint("hip_flexion_r").qposadr[0]
    assert float(state.data.qpos[hip]) > float(free.data.qpos[hip]) + 0.01
    np.testing.assert_allclose(free.info["exo_torque"], 0.0)


def test_the_step_symmetry_term_is_the_symmetry_index_at_each_heel_strike():
    """A strike records the heel distance as that leg's step length; the index counts once the other
    leg has stepped, as atsd3_jax.analysis.gait's |R - L| / mean(R, L); the weight must be >= 0."""
    from atsd3_jax.analysis.gait import symmetry_index
    from envs.l2m2019 import step_asymmetry

    heels = jnp.array([[1.0, 0.0], [0.4, 0.0]])  # 0.6 m apart
    none, both = jnp.array([False, False]), jnp.array([True, False])
    index, length = step_asymmetry(jnp.zeros(2), both, heels)
    assert float(index) == 0.0 and np.allclose(length, [0.6, 0.0])  # the left leg has not stepped
    index, length = step_asymmetry(length, jnp.array([False, True]), jnp.array([[1.0, 0.0], [1.5, 0.0]]))
    assert np.allclose(length, [0.6, 0.5]) and float(index) == pytest.approx(symmetry_index(0.6, 0.5))
    index, same = step_asymmetry(length, none, heels)
    assert float(index) == 0.0 and np.allclose(same, length)
    with pytest.raises(ValueError, match="w_step_symmetry"):
        L2M2019Config().replace(w_step_symmetry=-1.0)


@pytest.mark.extended  # 159 s in a cold suite (2026-12-23); the exo step, wrapper and adapting human stay in CI
def test_the_exo_controller_trains_over_the_impaired_reflex_walker(tmp_path):
    """CI size: AT_SD3 commands the ankle exoskeleton of the weak-plantarflexor patient under the
    reflex walker for a few chunks; no NaN, commands in [-1, 1], exo terms logged, the policy
    loads and evaluates with exo torque profiles in its rollout."""
    from atsd3_jax.analysis.evaluation import evaluate_run
    from atsd3_jax.training.run import load_policy, start_run

    small = {
        **SMALL_AT_SD3, "agent.actor_warmup_updates": 0, "train.steps_per_chunk": 20, "train.total_env_steps": 240,
        "train.eval_envs": 1, "train.eval_max_steps": 20, "train.eval_every_chunks": 3,
        "train.checkpoint_every_chunks": 3, "train.time_budget_s": 0, "env.w_metabolic": 0.5,
    }  # fmt: skip
    config = load_config(ROOT / "configs" / "exo_weak_plantarflexors.yaml", small)
    result, code = start_run(config, tmp_path / "run")
    assert code == 0
    assert result.trainer.action_size == 2 and (result.trainer.action_low, result.trainer.action_high) == (-1, 1)
    last = result.history[-1]
    assert last["updates"] > 0 and all(np.isfinite(v) for v in last.values() if isinstance(v, float))
    assert {"exo/torque_ankle_r", "exo/power_ankle_l", "metabolic", "reward/metabolic"} <= set(last)
    assert last["reward/metabolic"] < 0
    # the in-training evaluation's gait: 20 steps walked, the joints 1-3 SD from the normative curves
    assert last["eval/walked"] == 1.0 and 0.3 < last["eval/gait_rmse_sd"] < 10.0 and 0.1 < last["gait_deviation"] < 100
    policy = load_policy(tmp_path / "run")
    assert policy.config.env.patient.name == "weak_plantarflexors"
    out = evaluate_run(tmp_path / "run", episodes=1, seconds=0.5, log=lambda *_: None)
    assert out["basics"]["falls"] == 0
    rollout = np.load(tmp_path / "run" / "eval" / "rollout.npz")
    assert rollout["exo_torque"].shape[-2:] == (2, 3) and np.all(np.abs(rollout["exo_torque"]) <= 80.0 + 1e-3)


def test_render_marks_the_exo_torques(patient_env):
    """``atsd3 render``'s frames carry a marker per exo torque, coloured by torque / peak."""
    import os

    from atsd3_jax.analysis import render

    np.testing.assert_allclose(render.torque_colors(np.array([0.0]))[0], [0.6, 0.6, 0.6, 0.9])
    np.testing.assert_allclose(render.torque_colors(np.array([1.0, -2.0]))[:, :3], [[1.0, 0.55, 0.0], [0.55, 0.1, 0.8]])
    backend = os.environ.get("MUJOCO_GL", "egl")
    if not render.probe_backend(backend):
        pytest.skip(f"no offscreen OpenGL here (MUJOCO_GL={backend}): {render.INSTALL_HINT}")
    env = patient_env[0]
    renderer = render.LegRenderer(env, 160, 120)
    try:
        qpos, activation = np.asarray(env._qpos0), np.full(22, 0.1)
        plain = renderer.frame(qpos, activation).astype(int)
        marked = renderer.frame(qpos, activation, np.array([[60.0, 0.0, -80.0], [0.0, 0.0, 0.0]]))
        zero = renderer.frame(qpos, activation, np.zeros((2, 3))).astype(int)
    finally:
        renderer.close()
    assert len(renderer.exo_joints) == 3
    assert (np.abs(plain - marked).sum(-1) > 30).sum() > 20  # the markers show
    assert np.abs(zero - marked).sum() > 0  # and change with the torque


def test_gait_analysis_reports_symmetry_metabolic_cost_and_exo_profiles():
    """Step length per leg and its symmetry index, the metabolic proxy, and exo torque profiles over
    the gait cycle, on a synthetic 2-episode recording with a known gait."""
    from atsd3_jax.analysis import gait
    from envs.gait_reward import load_normative

    assert gait.symmetry_index(0.6, 0.4) == pytest.approx(0.4) and gait.symmetry_index(0.5, 0.5) == 0.0
    assert gait.symmetry_index(None, 0.5) is None
    dt, steps, episodes = 0.01, 400, 2
    t = np.arange(steps) * dt
    period = 1.0
    contact = np.zeros((steps, episodes, 2), bool)
    contact[:, :, 0] = ((t % period) < 0.6)[:, None]
    contact[:, :, 1] = (((t + 0.5) % period) < 0.6)[:, None]
    heel = np.zeros((steps, episodes, 2, 2))
    heel[:, :, 0, 0] = 0.6  # the right heel 0.6 m ahead of the left at every strike: both steps 0.6 m
    torque = np.zeros((steps, episodes, 2, 3))
    torque[:, :, 0, 2] = (20.0 * np.sin(2 * np.pi * t / period))[:, None]
    pelvis = np.stack([1.2 * t, 0 * t], -1)[:, None].repeat(2, 1)
    record = {
        "alive": np.ones((steps, episodes), bool), "contact": contact, "angles": np.zeros((steps, episodes, 2, 4)),
        "activation": np.full((steps, episodes, 22), 0.1), "pelvis_xy": pelvis,
        "pelvis_velocity": np.tile([1.2, 0.0], (steps, episodes, 1)),
        "target_velocity": np.tile([1.4, 0.0], (steps, episodes, 1)),
        "heel_xy": heel, "metabolic": np.full((steps, episodes), 0.02), "exo_torque": torque,
        "exo_power": torque * 2.0,
    }  # fmt: skip
    data = gait.analyse(record, dt, load_normative("free"), "free").to_json()
    b = data["basics"]
    assert b["step_length_right_m"] == pytest.approx(0.6) and b["step_length_symmetry_index"] == pytest.approx(0.0)
    assert b["metabolic_proxy"] == pytest.approx(0.02)
    assert b["metabolic_proxy_per_m"] == pytest.approx(0.02 * steps * dt / (1.2 * (steps - 1) * dt), rel=1e-6)
    assert set(b["exo_torque_abs_mean_nm"]) == {"ankle_r"}
    assert b["exo_torque_abs_mean_nm"]["ankle_r"] == pytest.approx(20 * 2 / np.pi, rel=0.02)
    profile = np.asarray(data["exo_cycle"]["torque"]["right"]["ankle"])
    assert profile.shape == (51,) and np.abs(profile).max() == pytest.approx(20.0, rel=0.05)
    assert "symmetry index 0.0%" in gait.format_table(data) and "ankle_r |torque|" in gait.format_table(data)


def test_compare_gait_sets_patients_side_by_side(tmp_path, capsys):
    """``atsd3 compare-gait``: rows from each run's eval/gait_metrics.json, ratios to the first run,
    and a clear error for a run without an evaluation (here the committed unassisted records)."""
    import json
    import shutil

    from atsd3_jax import cli
    from atsd3_jax.analysis.compare import compare_gait

    runs = []
    for name in ("unassisted_weak_plantarflexors", "assist_only_weak_plantarflexors", "unassisted_healthy"):
        (tmp_path / name / "eval").mkdir(parents=True)
        shutil.copy(ROOT / "benchmarks" / "results" / "patients" / name / "gait_metrics.json", tmp_path / name / "eval")
        runs.append(tmp_path / name)
    rows = compare_gait(runs, ["unassisted", "assisted", "healthy"])
    assert [r["label"] for r in rows] == ["unassisted", "assisted", "healthy"]
    assert rows[1]["basics"]["falls"] < rows[0]["basics"]["falls"] == 16
    ankle = rows[1]["rmse_sd"]["ankle_dorsiflexion"] / rows[0]["rmse_sd"]["ankle_dorsiflexion"]
    assert rows[1]["ratio"]["rmse_ankle_dorsiflexion"] == pytest.approx(ankle)
    assert rows[0]["ratio"]["metabolic_proxy"] == pytest.approx(1.0)
    out = tmp_path / "gait.json"
    assert cli.main(["compare-gait", *map(str, runs), "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "ratio to unassisted_weak_plantarflexors:" in printed and "RMSE ankle" in printed
    assert len(json.loads(out.read_text())) == 3
    with pytest.raises(FileNotFoundError, match="run `atsd3 evaluate"):
        compare_gait([tmp_path / "nothing"])


@pytest.mark.slow
def test_the_3d_leg_takes_a_patient_and_a_bilateral_exoskeleton():
    """The 3-D leg (hip adduction and rotation free) with ``hemiparetic_right`` and a bilateral
    hip-knee-ankle exoskeleton: six torques at the flexion axes, rate-limited, with their power,
    masses on both legs, and the right side's weaker muscles."""
    healthy = L2M2019Env(L2M2019Config())
    env = L2M2019Env(L2M2019Config().replace(patient="hemiparetic_right", exo="hip_knee_ankle"))
    names = env.exo.names
    assert sorted(names) == sorted(f"{j}_{s}" for s in "rl" for j in ("hip", "knee", "ankle"))
    assert env.action_size == N_MUSCLES + 6 and env.observation_size == 339 + 6
    for name, added in (("pelvis", 3.5), ("femur_r", 2.5), ("femur_l", 2.5), ("tibia_l", 2.0), ("calcn_r", 0.5)):
        assert env.mj_model.body(name).mass[0] - healthy.mj_model.body(name).mass[0] == pytest.approx(added)
    strength = np.asarray(
        env.physics.params.muscle.max_isometric_force / healthy.physics.params.muscle.max_isometric_force
    )
    right = np.array([env.mj_model.actuator(i).name.endswith("_r") for i in range(N_MUSCLES)])
    np.testing.assert_allclose(strength[right], 0.5, rtol=1e-6)
    np.testing.assert_allclose(strength[~right], 1.0, rtol=1e-6)
    reset, step = jax.jit(env.reset), jax.jit(env.step)
    state = reset(jax.random.PRNGKey(0))
    wanted = {"hip_r": 50.0, "hip_l": 50.0, "ankle_l": -50.0}  # 1000 N m/s for 5 x 10 ms, clinical signs
    command = np.array([0.5 + 0.5 * np.sign(wanted.get(n, 0.0)) for n in names])  # 0.5: no torque
    action = jnp.concatenate([jnp.full(N_MUSCLES, 0.05), jnp.asarray(command, jnp.float32)])
    for _ in range(5):
        state = step(state, action)
    torque = np.asarray(state.info["exo_torque"])
    np.testing.assert_allclose(torque, [wanted.get(n, 0.0) for n in names], atol=1e-4)
    qvel = state.data.qvel
    for side in ("r", "l"):
        rate = qvel[env.mj_model.joint(f"hip_flexion_{side}").dofadr[0]]
        assert float(state.metrics[f"exo/power_hip_{side}"]) == pytest.approx(50.0 * float(rate), rel=1e-4)
    record = env.gait_record(state)  # [legs (r, l), joints (hip, knee, ankle)]
    expected = [[wanted.get(f"{j}_{s}", 0.0) for j in ("hip", "knee", "ankle")] for s in "rl"]
    np.testing.assert_allclose(record["exo_torque"], expected, atol=1e-4)
    assert np.isfinite(float(state.reward)) and float(state.metrics["metabolic"]) > 0


def test_random_muscle_timing_draws_per_episode_and_acts_on_the_muscles():
    """``random_activation_time_scale`` / ``random_excitation_delay``: each reset draws a factor in
    [lo, hi] and a delay in 0..k; the factor scales every muscle's time constants, the delay hands
    each muscle the command of that many steps before; off, the env draws and changes nothing."""
    env = L2M2019Env(L2M2019Config().replace(**PLANAR, random_activation_time_scale=(0.9, 1.3),
                                               random_excitation_delay=2))  # fmt: skip
    draws = jax.vmap(env._random_muscle_timing)(jax.random.split(jax.random.PRNGKey(0), 64))
    scale, delay = np.asarray(draws["activation_time_scale"]), np.asarray(draws["excitation_delay"])
    assert scale.min() >= 0.9 and scale.max() <= 1.3 and scale.std() > 0.05
    assert set(delay.tolist()) == {0, 1, 2}
    healthy = env.physics.params.muscle
    params = env._muscle_params({"activation_time_scale": jnp.float32(1.25)}).muscle
    np.testing.assert_allclose(params.activation_time_constant, 1.25 * healthy.activation_time_constant, rtol=1e-6)
    np.testing.assert_allclose(params.deactivation_time_constant, 1.25 * healthy.deactivation_time_constant,
                               rtol=1e-6)  # fmt: skip
    np.testing.assert_array_equal(params.max_isometric_force, healthy.max_isometric_force)
    assert env._muscle_params({}) is None
    history = jnp.stack([jnp.full(22, 0.3), jnp.full(22, 0.6)])  # the last two commands, newest first
    for k, expected in ((0, 0.9), (1, 0.3), (2, 0.6)):
        state = SimpleNamespace(info={"excitation_history": history, "excitation_delay": jnp.int32(k)})
        got, _ = env._excitation(state, jnp.full(22, 0.9))
        np.testing.assert_allclose(got, expected)
    off = L2M2019Env(L2M2019Config().replace(**PLANAR))
    assert off._random_muscle_timing(jax.random.PRNGKey(0)) == {} and off._history_length == 0
    with pytest.raises(ValueError, match="random_activation_time_scale must be"):
        L2M2019Config().replace(random_activation_time_scale=(1.2, 0.9))
    with pytest.raises(ValueError, match=r"random_excitation_delay must be in 0\.\.20"):
        L2M2019Config().replace(random_excitation_delay=21)


@pytest.mark.extended
def test_random_muscle_timing_is_the_patient_of_the_episodes_draw():
    """An episode that drew delay 1 and factor 1.3 steps exactly as the patient with every muscle
    1.3x slower and 1 step late; one that drew delay 0 does not (two env compiles: extended)."""
    keys = jax.random.split(jax.random.PRNGKey(3), 8)  # delays drawn: 7 of 0, 1 of 1
    actions = jax.random.uniform(jax.random.PRNGKey(4), (4, 8, N_MUSCLES))  # [steps, episodes, 22]

    def rollout(env):
        def run(keys, actions):
            state = jax.vmap(env.reset)(keys)
            state = jax.lax.scan(lambda s, a: (jax.vmap(env.step)(s, a), None), state, actions)[0]
            return state.obs, state.info

        return jax.jit(run)(keys, actions)

    random = L2M2019Env(L2M2019Config().replace(**PLANAR, random_activation_time_scale=(1.3, 1.3),
                                                  random_excitation_delay=1))  # fmt: skip
    patient = L2M2019Env(L2M2019Config().replace(**PLANAR, patient={"activation_time_scale": ["all=1.3"],
                                                                    "excitation_delay": ["all=1"]}))  # fmt: skip
    (obs, info), (patient_obs, _) = rollout(random), rollout(patient)
    np.testing.assert_allclose(np.asarray(info["activation_time_scale"]), 1.3, rtol=1e-6)
    delayed = np.asarray(info["excitation_delay"]) == 1
    assert delayed.any() and not delayed.all(), np.asarray(info["excitation_delay"])
    np.testing.assert_array_equal(np.asarray(obs)[delayed], np.asarray(patient_obs)[delayed])
    assert np.all(np.abs(np.asarray(obs)[~delayed] - np.asarray(patient_obs)[~delayed]).max(axis=-1) > 1e-4)

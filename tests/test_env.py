"""The L2M2019 env: layout, reset values, reward terms, episode ends, batching and the NaN guard."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
from envs import gait_reward, target_field
from envs.l2m2019 import (
    BODY_OBS_SIZE,
    MAP_SIZE,
    L2M2019Config,
    basic_reward,
    leg_length,
    new_footstep,
    with_assist_scale,
)
from envs.leg_model import COORDINATES, PLANAR_LOCKED_COORDINATES
from envs.model.osim_reference import load_reference
from envs.wrappers import wrap_for_training

REF = load_reference()["l2m2019env_reference"]["obs_body_97_at_reset"]
# osim-rl's examples/sim_L2M2019_controller1.py pose with rightward speed 0 (shared/reference notes)
POSE = (1.7, 0.0, 0.9023245653983966, 0.20123038812855829,
        0.0, -0.6952390849304798, -0.3231075259785814, 0.1709011708233401,
        0.0, -0.05282323914341899, -0.8041966456860847, -0.17453292519943295)  # fmt: skip
# body-observation entries of the planar model's locked coordinates: pelvis roll, leftward velocity,
# list and rotation rates; per leg hip_abd angle and rate
LOCKED_OBS = [2, 4, 7, 8, 9 + 3, 9 + 7, 53 + 3, 53 + 7]
LEG_JOINTS = {"r": slice(9 + 3, 9 + 7), "l": slice(53 + 3, 53 + 7)}  # hip_abd, hip, knee, ankle angles


@pytest.fixture(scope="module")
def env():
    """The default config (1000-step limit: no time-limit bonus in the tests' rollouts)."""
    return envs.load("l2m2019")


@pytest.fixture(scope="module")
def reset_state(env):
    return jax.jit(env.reset)(jax.random.PRNGKey(0))


@pytest.fixture(scope="module")
def step(env):
    """``env.step`` compiled once for the module."""
    return jax.jit(env.step)


@pytest.fixture(scope="module")
def planar_env():
    return envs.load("l2m2019", {"time_limit": 40, "model": "planar"})


@pytest.fixture(scope="module")
def batch():
    """A batch of 3 auto-resetting envs, reset and step compiled once for the module."""
    env = wrap_for_training(envs.load("l2m2019", {"time_limit": 12}))
    return env, jax.jit(env.reset), jax.jit(env.step)


def test_sizes_and_registry(env):
    assert env.observation_size == MAP_SIZE + BODY_OBS_SIZE == 339
    assert env.action_size == 22 and env.dt == 0.01 and env.n_substeps == 10
    assert envs.ALL_ENVS == ("l2m2019", "pendulum")
    with pytest.raises(KeyError, match="unknown env 'walker'"):
        envs.load("walker")


def test_config_overrides_are_checked():
    with pytest.raises(KeyError, match="unknown config key 'difficulti'"):
        envs.load("l2m2019", {"difficulti": 3})
    with pytest.raises(TypeError, match="'difficulty' expects int"):
        envs.load("l2m2019", {"difficulty": "3"})
    with pytest.raises(ValueError, match="difficulty must be one of"):
        envs.load("l2m2019", {"difficulty": 5})
    with pytest.raises(ValueError, match="model must be one of 3d, planar, got '2D'"):
        envs.load("l2m2019", {"model": "2D"})
    with pytest.raises(ValueError, match="muscle_paths must be one of full_range, walking_range, got 'exact'"):
        envs.load("l2m2019", {"muscle_paths": "exact"})
    walking = envs.load("l2m2019", {"muscle_paths": "walking_range", "model": "planar"}).mj_model
    iliopsoas = walking.site("iliopsoas_r-S3").id  # the walking-range fit's own site
    assert walking.nq == 9 and not np.allclose(
        walking.site_pos[iliopsoas], envs.load("l2m2019").mj_model.site_pos[iliopsoas]
    )
    bad_poses = [([1.0] * 11, ValueError), ([*POSE[:-1], float("nan")], ValueError), ("pose", TypeError),
                 ([*POSE[:-1], "0"], TypeError), ([*POSE[:-1], True], TypeError)]  # fmt: skip
    for bad, error in bad_poses:
        with pytest.raises(error, match="init_pose"):
            envs.load("l2m2019", {"init_pose": bad})
    with pytest.raises(ValueError, match="init_pose and reset_from_gait"):
        envs.load("l2m2019", {"init_pose": list(POSE), "reset_from_gait": True})
    assert target_field.field_params(envs.load("l2m2019", {"reach_radius": 0.5}).config).reach_radius == 0.5
    # the physics step: a multiple of ctrl_dt's, in (0, ctrl_dt]
    assert envs.load("l2m2019", {"sim_dt": 0.0005}).n_substeps == 20
    assert envs.load("l2m2019").n_substeps == 10
    with pytest.raises(ValueError, match=r"ctrl_dt 0\.01 is not a multiple of the physics step 0\.0003"):
        envs.load("l2m2019", {"sim_dt": 0.0003})
    with pytest.raises(ValueError, match="sim_dt must be in"):
        envs.load("l2m2019", {"sim_dt": 0.02})
    c = envs.get_default_config("l2m2019")
    assert c.episode_steps == 1000 and c.replace(difficulty=3).episode_steps == 2500
    assert c.velocity_penalty == 1.0 and c.replace(difficulty=3).velocity_penalty == 3.0
    assert c.replace(velocity_weight=0.0).velocity_penalty == 0.0  # the penalty can be switched off


@pytest.mark.slow
def test_reset_observation_matches_l2m2019(reset_state):
    obs = np.asarray(reset_state.obs)
    assert obs.shape == (339,) and np.all(np.isfinite(obs))
    body = obs[MAP_SIZE:]
    ref = np.asarray(REF)
    pelvis_and_joints = np.r_[0:20, 53:64]  # pelvis, each leg's GRF, angles and rates
    np.testing.assert_allclose(body[pelvis_and_joints], ref[pelvis_and_joints], atol=2e-4)
    for leg in (20, 64):  # muscles: f, l close (MTU geometry is fitted), v = 0 at rest
        f, l, v = body[leg : leg + 33 : 3], body[leg + 1 : leg + 33 : 3], body[leg + 2 : leg + 33 : 3]
        np.testing.assert_allclose(f, ref[leg : leg + 33 : 3], atol=0.01)
        np.testing.assert_allclose(l, ref[leg + 1 : leg + 33 : 3], atol=0.02)
        assert np.abs(v).max() < 1e-3
    # the map at the pelvis points at the sink
    field = reset_state.info["field"]
    toward = np.asarray(field.sink) / np.linalg.norm(field.sink)
    at_pelvis = np.array([obs[60], obs[121 + 60]])
    assert np.dot(at_pelvis, toward) / np.linalg.norm(at_pelvis) > 0.999


def _info(**kw):
    base = {
        "since_footstep": jnp.zeros(2), "velocity_error": jnp.zeros(2), "footstep_new": jnp.asarray(False),
        "footsteps": jnp.asarray(0), "target_reached": jnp.asarray(False),
    }  # fmt: skip
    return {**base, **kw}


def test_footstep_reward_on_a_scripted_contact_sequence():
    """Right foot lands at step 3, left at step 6; the reward settles one step later."""
    c = L2M2019Config(difficulty=2)
    contacts = [(True, True), (False, True), (False, True), (True, True), (True, False), (True, False), (True, True)]
    info = _info()
    prev = jnp.asarray(contacts[0])
    rewards = []
    for contact in contacts[1:]:
        terms, since, vel_err = basic_reward(
            c, info, jnp.asarray([0.2, -0.1]), 1.5, jnp.asarray(False), jnp.asarray(False)
        )
        rewards.append({k: float(v) for k, v in terms.items()})
        step = new_footstep(prev, jnp.asarray(contact))
        info = _info(since_footstep=since, velocity_error=vel_err, footstep_new=step)
        prev = jnp.asarray(contact)
    footstep = [r["footstep"] for r in rewards]
    assert np.nonzero(footstep)[0].tolist() == [3]  # landing at step 3 is paid at step 4
    assert footstep[3] == pytest.approx(10 * 0.04)  # 4 control steps since reset
    assert rewards[3]["velocity"] == pytest.approx(-np.hypot(0.2, -0.1) * 0.04)
    assert rewards[3]["effort"] == pytest.approx(-1.5 * 0.04)
    assert all(r["alive"] == pytest.approx(0.1) for r in rewards)
    assert float(new_footstep(jnp.asarray([False, True]), jnp.asarray([True, True])))


def test_target_bonus_and_velocity_weight_at_difficulty_3():
    c3 = L2M2019Config(difficulty=3)
    terms, *_ = basic_reward(c3, _info(target_reached=jnp.asarray(True), footstep_new=jnp.asarray(True)),
                             jnp.asarray([1.0, 0.0]), 0.0, jnp.asarray(False), jnp.asarray(False))  # fmt: skip
    assert float(terms["target"]) == 500.0
    assert float(terms["velocity"]) == pytest.approx(-3.0 * 0.01)
    c2 = L2M2019Config(difficulty=2)
    terms, *_ = basic_reward(c2, _info(target_reached=jnp.asarray(True)), jnp.zeros(2), 0.0,
                             jnp.asarray(False), jnp.asarray(True))  # fmt: skip
    assert float(terms["target"]) == 0.0
    assert float(terms["time_limit"]) == pytest.approx(10 * 0.01 + 10)


@pytest.mark.slow
def test_truncation_termination_and_auto_reset(batch):
    _, reset, step = batch
    state = reset(jax.random.split(jax.random.PRNGKey(1), 3))
    actions = jnp.full((3, 22), 0.05)
    # push env 2 below the termination height
    for t in range(12):
        if t == 5:
            state = state.tree_replace({"data.qpos": state.data.qpos.at[2, 1].set(0.5)})
        state = step(state, actions)
        if t == 5:
            assert state.done.tolist() == [0.0, 0.0, 1.0]
            assert float(state.info["truncation"][2]) == 0.0  # terminated, not truncated
            assert int(state.info["step"][2]) == 0 and float(state.info["finished_length"][2]) == 6
            assert float(state.info["last_obs"][2, MAP_SIZE]) < 0.6  # the episode ended on the low pelvis
    # envs 0 and 1 reach the 12-step limit: truncated, reset, fresh target fields
    assert state.done.tolist()[:2] == [1.0, 1.0]
    assert state.info["truncation"].tolist()[:2] == [1.0, 1.0]
    assert state.info["step"].tolist() == [0, 0, 6]
    assert np.all(np.isfinite(np.asarray(state.obs)))


@pytest.mark.slow
def test_nan_in_one_env_resets_only_that_env(batch):
    _, reset, step = batch
    state = reset(jax.random.split(jax.random.PRNGKey(2), 3))
    actions = jnp.full((3, 22), 0.05)
    state = step(state, actions)
    bad = state.tree_replace({"data.qvel": state.data.qvel.at[1, 4].set(jnp.nan)})
    out = step(bad, actions)
    ref = step(state, actions)
    assert out.metrics["unstable_resets"].tolist() == [0.0, 1.0, 0.0]
    assert out.done.tolist() == [0.0, 1.0, 0.0] and float(out.reward[1]) == 0.0
    assert np.all(np.isfinite(np.asarray(out.obs)))
    for i in (0, 2):  # the other envs are untouched
        np.testing.assert_array_equal(np.asarray(out.obs[i]), np.asarray(ref.obs[i]))


@pytest.mark.slow
def test_batch_of_seeds_has_different_fields(batch):
    _, reset, _ = batch
    state = reset(jax.random.split(jax.random.PRNGKey(3), 3))
    sinks = np.asarray(state.info["field"].sink)
    assert len({tuple(np.round(s, 4)) for s in sinks}) == 3
    maps = np.asarray(state.obs[:, :MAP_SIZE])
    assert not np.allclose(maps[0], maps[1])
    again = reset(jax.random.split(jax.random.PRNGKey(3), 3))
    np.testing.assert_array_equal(np.asarray(again.obs), np.asarray(state.obs))  # same seed, same state


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"reset_from_gait": True, "init_qpos_noise": 0.01, "gait_phase": "clock"},
        {"model": "planar", "init_pose": POSE, "init_qpos_noise": 0.01},
    ],
)
def test_reset_and_step_states_have_one_structure(overrides):
    """Same pytree, shapes and dtypes and no weak types: a training scan compiles once."""
    env = wrap_for_training(envs.load("l2m2019", overrides))
    first = jax.eval_shape(env.reset, jax.random.split(jax.random.PRNGKey(0), 2))
    after = jax.eval_shape(env.step, first, jax.ShapeDtypeStruct((2, 22), jnp.float32))
    assert jax.tree.structure(first) == jax.tree.structure(after)
    for a, b in zip(jax.tree.leaves(first), jax.tree.leaves(after), strict=True):
        assert (a.shape, a.dtype, a.weak_type) == (b.shape, b.dtype, False)
    terms = [k for k in after.metrics if k.startswith("reward/")]
    assert sorted(terms) == sorted(f"reward/{t}" for t in envs.l2m2019.L2M2019Env.reward_terms)


def test_gait_g_max_is_checked():
    from envs.l2m2019 import validate_config

    for bad in ({"gait_G_max": 0.0}, {"gait_G_max": -0.05}, {"gait_G_max": 0.1}, {"alive_reward": 0.04}):
        with pytest.raises(ValueError, match="gait_G_max"):
            envs.load("l2m2019", bad)
    validate_config(L2M2019Config(gait_G_max=0.09))
    validate_config(L2M2019Config(gait_reward=False, gait_G_max=0.0))  # unused without R_g


@pytest.mark.slow
def test_standing_alive_scores_more_than_zero_every_step(env, reset_state, step):
    """Standing from the default reset at a constant 0.05 excitation: the contact clock runs into
    the swing part of the curves (knee flexion ~60 deg) at ~0.7 s, where the paper's linear G part
    (-0.11..-0.15) had outweighed alive + F (steps 71-85 scored -0.04..0); bounded by gait_G_max,
    every alive step scores > 0."""
    c = env.config
    state = reset_state
    for t in range(85):
        state = step(state, jnp.full(22, 0.05))
        assert float(state.done) == 0.0 and float(state.metrics["pelvis_height"]) > c.termination_height + 0.2
        assert float(state.reward) > 0.0, (t, {k: float(v) for k, v in state.metrics.items() if "reward/" in k})
        assert float(state.metrics["reward/gait_G"]) >= np.float32(-c.gait_G_max)
    assert float(state.metrics["reward/gait_G"]) < -0.02  # the penalty is still on


@pytest.mark.slow
def test_reward_is_the_sum_of_its_terms(reset_state, step):
    state = step(reset_state, jnp.full(22, 0.2))
    total = sum(float(v) for k, v in state.metrics.items() if k.startswith("reward/"))
    assert float(state.reward) == pytest.approx(total, rel=1e-5, abs=1e-6)
    assert float(state.metrics["reward/gait_F"]) > 0 and float(state.metrics["reward/alive"]) == pytest.approx(0.1)


@pytest.mark.slow
@pytest.mark.parametrize("pattern", ["rest005", "extensors_both", "sine"])
def test_body_observation_follows_opensim(reset_state, step, rollouts, pattern):
    """Replaying OpenSim's excitations, every moving body-observation entry correlates with what
    L2M2019Env observed (a sign or layout error gives a negative correlation)."""
    r = next(r for r in rollouts["rollouts"] if r["pattern"] == pattern)
    state = reset_state  # reset(PRNGKey(0))
    ours = [np.asarray(state.obs[MAP_SIZE:])]
    for a in r["actions"][:30]:
        state = step(state, jnp.asarray(a, jnp.float32))
        ours.append(np.asarray(state.obs[MAP_SIZE:]))
    ours, ref = np.array(ours), np.asarray(r["body_obs"][:31])
    moving = ref.std(0) > 0.02
    fiber_velocity = np.zeros(BODY_OBS_SIZE, bool)
    fiber_velocity[[leg + 3 * k + 2 for leg in (20, 64) for k in range(11)]] = True
    corr = {i: np.corrcoef(ours[:, i], ref[:, i])[0, 1] for i in np.flatnonzero(moving)}
    low = {i: round(float(c), 2) for i, c in corr.items() if c <= 0.5 and not fiber_velocity[i]}
    assert not low, low
    # fiber velocities are stiff functions of the state (tendon compliance): judged as a group
    assert np.median([c for i, c in corr.items() if fiber_velocity[i]]) > 0.7
    assert np.abs(ours[:, 0] - ref[:, 0]).max() < 0.03  # pelvis height, m
    vertical_grf = [11, 55]
    assert np.abs(ours[:, vertical_grf] - ref[:, vertical_grf]).max() < 0.3  # body weights


@pytest.mark.slow
def test_planar_reset_observation_equals_3d(reset_state, planar_env):
    planar = jax.jit(planar_env.reset)(jax.random.PRNGKey(0))
    obs, ref = np.asarray(planar.obs), np.asarray(reset_state.obs)
    assert obs.shape == (339,) and np.all(np.isfinite(obs))
    assert np.all(obs[MAP_SIZE + np.array(LOCKED_OBS)] == 0.0)
    np.testing.assert_allclose(obs, ref, atol=1e-5)
    assert planar.data.qpos.shape == (9,)


@pytest.mark.slow
def test_planar_rollout_stays_planar(planar_env):
    reset, step = jax.jit(planar_env.reset), jax.jit(planar_env.step)
    state = reset(jax.random.PRNGKey(4))
    locked = [COORDINATES.index(c) for c in PLANAR_LOCKED_COORDINATES]
    for t in range(4):
        state = step(state, jnp.full(22, 0.1 * t))
        for x in (state.data.qpos, state.data.qvel):
            assert np.all(np.asarray(planar_env.coordinates(x))[locked] == 0.0)
        assert np.all(np.asarray(state.obs)[MAP_SIZE + np.array(LOCKED_OBS)] == 0.0)
        assert np.all(np.isfinite(np.asarray(state.obs))) and np.isfinite(float(state.reward))
    record = planar_env.gait_record(state)
    assert record["qpos"].shape == (9,) and np.all(np.asarray(record["angles"])[:, 1] == 0.0)  # hip adduction
    assert float(state.data.qvel[0]) != 0.0  # it moves


@pytest.mark.slow
def test_init_pose_is_osim_rl_reset():
    env = envs.load("l2m2019", {"init_pose": list(POSE)})
    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    p = np.asarray(POSE, np.float32)
    want = dict.fromkeys(COORDINATES, 0.0)
    want.update(pelvis_ty=p[2], pelvis_tilt=-p[3])
    for k, side in enumerate("rl"):
        want.update({f"hip_adduction_{side}": -p[4 + 4 * k], f"hip_flexion_{side}": -p[5 + 4 * k],
                     f"knee_angle_{side}": p[6 + 4 * k], f"ankle_angle_{side}": -p[7 + 4 * k]})  # fmt: skip
    qvel = np.zeros(14, np.float32)
    qvel[COORDINATES.index("pelvis_tx")], qvel[COORDINATES.index("pelvis_tz")] = p[0], p[1]
    np.testing.assert_array_equal(np.asarray(state.data.qpos), np.float32([want[c] for c in COORDINATES]))
    np.testing.assert_array_equal(np.asarray(state.data.qvel), qvel)
    # pelvis translation lengthens no muscle: the static equilibrium is OpenSim's equilibrateMuscles
    assert np.abs(np.asarray(state.data._impl.ten_velocity)).max() < 1e-6
    body = np.asarray(state.obs[MAP_SIZE:])
    assert body[[0, 1, 3, 4]] == pytest.approx([p[2], p[3], 1.7, 0.0], abs=1e-6)  # height, pitch, fwd, left
    # L2M2019's obs: hip_abd = -hip_adduction = P4, hip = -hip_flexion = P5, knee = P6, ankle = -ankle = P7
    np.testing.assert_array_equal(body[LEG_JOINTS["r"]], p[4:8])
    np.testing.assert_array_equal(body[LEG_JOINTS["l"]], p[8:12])
    fiber_velocity = np.concatenate([body[leg + 2 : leg + 33 : 3] for leg in (20, 64)])
    assert np.abs(fiber_velocity).max() < 1e-3


def test_planar_init_pose_ignores_locked_coordinates():
    pose = list(POSE)
    pose[1], pose[4], pose[8] = 0.3, 0.1, -0.2  # rightward speed, hip adductions: locked on the planar leg
    env = envs.load("l2m2019", {"model": "planar", "init_pose": pose})
    env3d = envs.load("l2m2019", {"init_pose": pose})
    for x, x3d in ((env._qpos0, env3d._qpos0), (env._qvel0, env3d._qvel0)):
        full = np.asarray(env.coordinates(jnp.asarray(x)))
        locked = [COORDINATES.index(c) for c in PLANAR_LOCKED_COORDINATES]
        assert np.all(full[locked] == 0.0)
        keep = [i for i in range(14) if i not in locked]
        np.testing.assert_array_equal(full[keep], np.float32(x3d)[keep])


@pytest.mark.slow
def test_reset_from_gait_sets_normative_rates_and_speed():
    env = envs.load("l2m2019", {"reset_from_gait": True, "gait_speed": "free"})
    norm = gait_reward.load_normative("free")
    speed = 0.43 * np.sqrt(9.80665 * leg_length(env.mj_model))
    assert leg_length(env.mj_model) == pytest.approx(0.8998, abs=1e-4)
    qpos, qvel, _ = jax.jit(env.gait_state)(jnp.asarray(env._qpos0, jnp.float32), jnp.float32(0.0))
    q, v = np.asarray(env.coordinates(qpos)), np.asarray(env.coordinates(qvel))
    assert v[COORDINATES.index("pelvis_tx")] == pytest.approx(speed, rel=1e-6)
    cycle = norm.mean[:, :-1]  # 0 % = 100 %: the right leg at 0 % differentiates across the wrap
    for side, k in (("r", 0), ("l", 25)):  # phase 0 %: left leg at 50 % (grid point 25)
        for j, joint in enumerate(gait_reward.JOINTS):
            i = COORDINATES.index(f"{gait_reward.COORDINATE_OF[joint]}_{side}")
            sign = gait_reward.CLINICAL_SIGN[joint]
            slope = (cycle[j, (k + 1) % 50] - cycle[j, k - 1]) / 4.0  # degrees per % of the cycle
            assert v[i] == pytest.approx(sign * np.radians(slope) * 100 / 1.1, rel=1e-5, abs=1e-6), (side, joint)
            assert q[i] == pytest.approx(sign * np.radians(norm.mean[j, k]), abs=1e-6)
    others = [COORDINATES.index(c) for c in ("pelvis_ty", "pelvis_tz", "pelvis_tilt", "pelvis_list", "pelvis_rotation")]
    assert np.all(v[others] == 0.0)
    state = jax.jit(env.reset)(jax.random.PRNGKey(5))
    assert np.all(np.isfinite(np.asarray(state.obs)))
    assert float(state.obs[MAP_SIZE + 3]) == pytest.approx(speed, rel=1e-6)  # forward velocity obs
    assert np.abs(np.asarray(state.data.qvel)[6:]).max() > 0.1  # the legs move


def test_the_training_wheels_torque_and_its_checks(reset_state):
    """``assist_stiffness`` / ``assist_damping``: -k angle - b rate on the pelvis tilt, list and yaw
    coordinates and nothing else; wrong sizes, negative gains and gains on the planar leg's locked
    coordinates are named."""
    env = envs.load("l2m2019", {"assist_stiffness": [0.0, 200.0, 500.0], "assist_damping": [0.0, 50.0, 100.0]})
    angles = {"pelvis_tilt": 0.1, "pelvis_list": -0.05, "pelvis_rotation": 0.3}
    rates = {"pelvis_tilt": 1.0, "pelvis_list": 0.4, "pelvis_rotation": -2.0}
    d = reset_state.data
    for name in angles:
        qpos, qvel = d.qpos.at[env._qadr[name]].set(angles[name]), d.qvel.at[env._dadr[name]].set(rates[name])
        d = d.replace(qpos=qpos, qvel=qvel)
    torque = np.asarray(env._assist(d))
    expected = np.zeros_like(torque)
    expected[env._dadr["pelvis_list"]] = -200.0 * -0.05 - 50.0 * 0.4
    expected[env._dadr["pelvis_rotation"]] = -500.0 * 0.3 - 100.0 * -2.0
    np.testing.assert_allclose(torque, expected, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(env._assist(d, 0.25)), 0.25 * expected, rtol=1e-6)  # a curriculum's scale
    assisted = jax.eval_shape(env.reset, jax.random.PRNGKey(0))
    assert "assist_scale" in assisted.info
    assert "assist_scale" not in reset_state.info  # an env without wheels keeps its state as it was
    batch = assisted.replace(info={**assisted.info, "assist_scale": jnp.ones(3)})  # a batch of 3 envs' scales
    np.testing.assert_array_equal(with_assist_scale(batch, 0.25).info["assist_scale"], [0.25] * 3)
    assert with_assist_scale(reset_state, 0.25) is reset_state
    with pytest.raises(ValueError, match=r"assist_damping must be \(\) or 3 numbers >= 0"):
        L2M2019Config().replace(assist_damping=[1.0, 2.0])
    with pytest.raises(ValueError, match="assist_stiffness must be"):
        L2M2019Config().replace(assist_stiffness=[0.0, -1.0, 0.0])
    with pytest.raises(ValueError, match="the planar leg has no pelvis list or rotation"):
        L2M2019Config().replace(model="planar", assist_damping=[0.0, 0.0, 10.0])
    L2M2019Config().replace(model="planar", assist_damping=[10.0, 0.0, 0.0])  # the tilt is the planar leg's

"""The MJCF leg: names, signs, sizes, mass, generation, kinematics against OpenSim."""

import json

import mujoco
import numpy as np
import pytest
from mujoco import mjx

from envs import COORDINATES, MUSCLES, coordinates_to_qpos, load_mj_model
from envs.leg_model import (
    MODELS,
    MUSCLE_PATHS,
    PLANAR_LOCKED_COORDINATES,
    TOTAL_MASS,
    coordinate_index,
    joint_coordinates,
    model_file,
)
from envs.model import build_mjcf, fidelity, fit_paths
from envs.model.osim_reference import OsimModel

# OpenSim ground (x forward, y up, z right) inside MuJoCo's world (z up).
GROUND_IN_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
OSIM_BODIES = ("pelvis", "torso", "femur_r", "tibia_r", "talus_r", "calcn_r", "toes_r",
               "femur_l", "tibia_l", "talus_l", "calcn_l", "toes_l")  # fmt: skip


def test_sizes_and_names(mj_model):
    m = mj_model
    assert (m.nq, m.nv, m.nu, m.ntendon, m.na) == (14, 14, 22, 22, 0)
    assert tuple(m.joint(i).name for i in range(m.njnt)) == COORDINATES
    assert tuple(m.actuator(i).name for i in range(m.nu)) == MUSCLES
    assert tuple(m.tendon(i).name for i in range(m.ntendon)) == MUSCLES
    assert MUSCLES[:11] == ("abd_r", "add_r", "hamstrings_r", "bifemsh_r", "glut_max_r", "iliopsoas_r",
                            "rect_fem_r", "vasti_r", "gastroc_r", "soleus_r", "tib_ant_r")  # fmt: skip
    for i in range(m.nu):
        assert m.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_TENDON
        assert m.actuator_trnid[i, 0] == m.tendon(m.actuator(i).name).id


def test_mass_and_inertia_from_osim(mj_model):
    assert float(mj_model.body_mass.sum()) == pytest.approx(TOTAL_MASS, abs=1e-9)
    ref = {b["name"]: b for b in OsimModel().ref["bodies"]}
    for name in OSIM_BODIES:
        body = mj_model.body(name)
        assert body.mass[0] == pytest.approx(ref[name]["mass"])
        i = ref[name]["inertia_about_com"]
        assert body.inertia == pytest.approx([i["xx"], i["yy"], i["zz"]])
        assert body.ipos == pytest.approx(ref[name]["mass_center"])


@pytest.fixture(scope="module")
def planar_model():
    return load_mj_model(model="planar")


def test_planar_model_is_the_3d_one_without_five_joints(mj_model, planar_model):
    m, p = mj_model, planar_model
    planar_joints = tuple(c for c in COORDINATES if c not in PLANAR_LOCKED_COORDINATES)
    assert len(planar_joints) == 9 and (p.nq, p.nv, p.nu, p.ntendon) == (9, 9, 22, 22)
    assert tuple(p.joint(i).name for i in range(p.njnt)) == planar_joints
    for kind, n in (("actuator", "nu"), ("tendon", "ntendon"), ("body", "nbody"), ("site", "nsite")):
        names = [tuple(getattr(x, kind)(i).name for i in range(getattr(x, n))) for x in (m, p)]
        assert names[0] == names[1], kind
    assert tuple(p.actuator(i).name for i in range(p.nu)) == MUSCLES
    assert float(p.body_mass.sum()) == pytest.approx(TOTAL_MASS, abs=1e-9)
    for field in ("body_mass", "body_inertia", "body_ipos", "body_pos", "site_pos", "actuator_user", "site_user"):
        np.testing.assert_array_equal(getattr(p, field), getattr(m, field), err_msg=field)
    np.testing.assert_array_equal(p.key("l2m2019_reset").qpos, coordinates_to_qpos(p, {}))
    assert load_mj_model(MODELS["planar"]).nq == 9


def test_planar_kinematics_equal_3d_at_zero_locked_coordinates(mj_model, planar_model):
    pose = _random_walking_pose(np.random.default_rng(1))
    pose.update(dict.fromkeys(PLANAR_LOCKED_COORDINATES, 0.0))
    datas = []
    for m in (mj_model, planar_model):
        d = mujoco.MjData(m)
        d.qpos[:] = coordinates_to_qpos(m, pose)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_tendon(m, d)
        datas.append(d)
    for field in ("xpos", "xmat", "site_xpos", "ten_length"):
        np.testing.assert_allclose(getattr(datas[1], field), getattr(datas[0], field), atol=1e-12, err_msg=field)


def test_coordinate_maps(mj_model, planar_model):
    np.testing.assert_array_equal(coordinate_index(mj_model), np.arange(14))
    np.testing.assert_array_equal(joint_coordinates(mj_model), np.arange(14))
    index = coordinate_index(planar_model)
    locked = [COORDINATES.index(c) for c in PLANAR_LOCKED_COORDINATES]
    assert set(index[locked]) == {planar_model.nq}  # the padding 0
    assert index[joint_coordinates(planar_model)].tolist() == list(range(9))  # one inverts the other
    q = coordinates_to_qpos(planar_model, {"knee_angle_l": -0.5, "pelvis_list": 0.0, "hip_adduction_r": 0.0})
    assert np.append(q, 0.0)[index][COORDINATES.index("knee_angle_l")] == -0.5
    with pytest.raises(ValueError, match=r"coordinate 'hip_adduction_l' is locked at 0\.0"):
        coordinates_to_qpos(planar_model, {"hip_adduction_l": 0.1})
    with pytest.raises(ValueError, match="unknown leg model 'sagittal'"):
        load_mj_model(model="sagittal")


@pytest.mark.parametrize("muscle_paths", list(MUSCLE_PATHS))
@pytest.mark.parametrize("model", list(MODELS))
def test_generated_model_is_up_to_date(model, muscle_paths):
    text = build_mjcf.build(model=model, muscle_paths=muscle_paths)
    assert model_file(model, muscle_paths).read_text() == text, "run: python -m envs.model.build_mjcf"


def test_build_check_covers_both_models(tmp_path, capsys):
    assert build_mjcf.main(["--check"]) == 0
    assert build_mjcf.main(["--out-dir", str(tmp_path)]) == 0
    expected = [model_file(m, p).name for m in MODELS for p in MUSCLE_PATHS]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(expected)
    (tmp_path / MODELS["planar"].name).write_text("stale")
    assert build_mjcf.main(["--check", "--out-dir", str(tmp_path)]) == 1
    assert "gait14dof22musc_planar.xml differs" in capsys.readouterr().out


def test_path_fit_reproduces():
    """Re-running the fit reaches the committed approximation: the same cost, the same sites.

    The vasti objective is flat to ~1e-5 of its cost along a direction in which a via site
    moves ~0.07 mm, and the optimiser's path through it depends on the CPU's floating-point
    kernels (an AVX2-only EPYC lands 0.067 mm from the committed site, at a cost 7.5e-6 higher).
    So the sites must agree to 0.1 mm, far below the 2 mm moment-arm unit of the fit, and the
    cost to 1e-4 of itself, with the committed fit no worse than the refit.
    """
    osim = OsimModel()
    committed = json.loads(build_mjcf.PATH_FIT_JSON.read_text())
    assert fit_paths.fit_knee(osim) == committed["knee"]
    fresh = fit_paths.initial_paths(osim)
    for muscle in ("vasti", "gastroc"):
        path_fit = {"knee": committed["knee"], "muscles": fresh}
        free = [k for k, el in enumerate(fresh[muscle]["path"]) if el.get("fit_site")]
        refit = fit_paths.fit_muscle(muscle, path_fit, osim, free)
        residuals = fit_paths.fit_residuals(muscle, path_fit, osim)
        refit_cost = float(np.sum(residuals(refit) ** 2))
        committed_cost = float(np.sum(residuals(committed["muscles"][muscle]) ** 2))
        assert committed_cost <= refit_cost * (1 + 1e-4)
        assert refit_cost == pytest.approx(committed_cost, rel=1e-4)
        assert committed_cost < 0.5 * float(np.sum(residuals(fresh[muscle]) ** 2))  # the fit did work
        for a, b in zip(refit["path"], committed["muscles"][muscle]["path"], strict=True):
            assert a["body"] == b["body"]
            assert a["pos"] == pytest.approx(b["pos"], abs=1e-4)


def test_walking_range_paths_differ_only_in_the_fitted_sites_and_meet_the_targets(mj_model):
    """The walking-range fit (``env.muscle_paths: walking_range``): the same model but for the fitted via
    sites; the iliopsoas' conditional point, active over all of walking's hip flexion, back where the
    .osim has it; and the geometry targets met at the reference poses."""
    walking = load_mj_model(muscle_paths="walking_range")
    for field in ("body_mass", "body_inertia", "body_pos", "jnt_pos", "actuator_user", "site_user", "site_size"):
        np.testing.assert_array_equal(getattr(walking, field), getattr(mj_model, field), err_msg=field)
    moved = {
        walking.site(i).name for i in range(walking.nsite) if not np.allclose(walking.site_pos[i], mj_model.site_pos[i])
    }
    assert moved and all(name.split("-")[0].rsplit("_", 1)[0] in fit_paths.MUSCLE_COORDS for name in moved), moved
    fit = json.loads(build_mjcf.PATH_FIT_WALKING_JSON.read_text())
    osim = OsimModel()
    p3 = next(p for p in osim.muscles["iliopsoas_r"]["path_points"] if p["type"] == "ConditionalPathPoint")
    assert p3["active_range"][1] >= np.radians(fit_paths.FIT_RANGES["hip_flexion"][1][1]) - 1e-6  # all of walking
    assert fit["muscles"]["iliopsoas"]["path"][2]["pos"] == pytest.approx(p3["location"], abs=1e-4)
    summary = fidelity.geometry_summary(fidelity.geometry_errors(walking))
    assert summary["max_length_error_pct"] <= fidelity.TARGETS["max_length_error_pct"]
    assert summary["moment_arm_rms_mm"] <= fidelity.TARGETS["moment_arm_rms_mm"]
    with pytest.raises(ValueError, match="unknown muscle paths 'exact'"):
        load_mj_model(muscle_paths="exact")


def test_a_knee_fitted_over_a_narrower_range_follows_the_tibia_closer_there():
    """``fit_knee``'s range (``benchmarks/sim_step_agreement.py --knee-fit``): the default reproduces the
    committed hinge; fitted over -30..5 deg alone, the tibia's origin stays within 0.6 mm there, where
    the committed whole-range hinge is off by up to 1.5 mm over walking's range."""
    osim = OsimModel()
    committed = json.loads(build_mjcf.PATH_FIT_JSON.read_text())["knee"]
    assert fit_paths.fit_knee(osim) == committed
    narrow = fit_paths.fit_knee(osim, (-30.0, 5.0))
    assert narrow["tibia_pos"] == committed["tibia_pos"] and narrow["hinge_pos"] != committed["hinge_pos"]
    assert narrow["max_error_m"] < 0.6e-3 < committed["max_error_walking_range_m"]


def test_loads_into_mjx_without_constraints(mj_model):
    mjx_model = mjx.put_model(mj_model)
    assert mjx_model.nu == 22
    d = mujoco.MjData(mj_model)
    d.qpos[:] = coordinates_to_qpos(mj_model, {})
    mujoco.mj_forward(mj_model, d)
    assert d.ncon == 0 and d.nefc == 0  # contact and limits are force laws, not constraints
    assert mj_model.opt.jacobian == mujoco.mjtJacobian.mjJAC_SPARSE  # no LAPACK Cholesky in MJX


def test_coordinates_to_qpos(mj_model):
    q = coordinates_to_qpos(mj_model, {})
    assert q[mj_model.joint("pelvis_ty").qposadr[0]] == pytest.approx(0.94)
    assert np.count_nonzero(q) == 1
    q = coordinates_to_qpos(mj_model, {"knee_angle_l": -0.5, "lumbar_extension": -0.0872665})
    assert q[mj_model.joint("knee_angle_l").qposadr[0]] == -0.5
    with pytest.raises(KeyError, match="unknown coordinate 'knee_r'"):
        coordinates_to_qpos(mj_model, {"knee_r": 0.1})
    with pytest.raises(ValueError, match="locked"):
        coordinates_to_qpos(mj_model, {"hip_rotation_r": 0.2})


def test_load_mj_model_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="leg model not found"):
        load_mj_model(tmp_path / "nope.xml")


def _random_walking_pose(rng):
    deg = np.pi / 180
    pose = {
        "pelvis_tx": rng.uniform(-1, 1), "pelvis_ty": rng.uniform(0.8, 1.0), "pelvis_tz": rng.uniform(-1, 1),
        "pelvis_tilt": rng.uniform(-30, 30) * deg, "pelvis_list": rng.uniform(-20, 20) * deg,
        "pelvis_rotation": rng.uniform(-90, 90) * deg,
    }  # fmt: skip
    for side in "rl":
        pose[f"hip_flexion_{side}"] = rng.uniform(-30, 60) * deg
        pose[f"hip_adduction_{side}"] = rng.uniform(-20, 20) * deg
        pose[f"knee_angle_{side}"] = rng.uniform(-80, 5) * deg
        pose[f"ankle_angle_{side}"] = rng.uniform(-40, 25) * deg
    return pose


def test_kinematics_and_signs_match_opensim(mj_model):
    """Body frames in random poses: orientations exact, positions within the knee-fit error."""
    osim = OsimModel()
    d = mujoco.MjData(mj_model)
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(25):
        pose = _random_walking_pose(rng)
        d.qpos[:] = coordinates_to_qpos(mj_model, pose)
        mujoco.mj_kinematics(mj_model, d)
        ref = osim.body_poses(pose)
        for name in OSIM_BODIES:
            b = mj_model.body(name).id
            pos = GROUND_IN_WORLD.T @ d.xpos[b]
            rot = GROUND_IN_WORLD.T @ d.xmat[b].reshape(3, 3)
            assert rot == pytest.approx(ref[name][1], abs=1e-9), name
            err = float(np.linalg.norm(pos - ref[name][0]))
            exact = name in ("pelvis", "torso", "femur_r", "femur_l")
            assert err < (1e-9 if exact else 1.5e-3), (name, err)
            worst = max(worst, err)
    assert worst > 0  # the knee is an approximation, and the test can see it

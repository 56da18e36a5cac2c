"""The MJCF leg: names, signs, sizes, mass, generation, kinematics against OpenSim."""

import json

import mujoco
import numpy as np
import pytest
from mujoco import mjx

from envs import COORDINATES, MUSCLES, coordinates_to_qpos, load_mj_model
from envs.leg_model import MODEL_XML, TOTAL_MASS
from envs.model import build_mjcf, fit_paths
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


def test_generated_model_is_up_to_date():
    assert MODEL_XML.read_text() == build_mjcf.build(), "run: python -m envs.model.build_mjcf"


def test_path_fit_reproduces():
    """Re-running the fit gives the committed approximation (to the 6 decimals it stores)."""
    osim = OsimModel()
    committed = json.loads(build_mjcf.PATH_FIT_JSON.read_text())
    assert fit_paths.fit_knee(osim) == committed["knee"]
    fresh = fit_paths.initial_paths(osim)
    for muscle in ("vasti", "gastroc"):
        free = [k for k, el in enumerate(fresh[muscle]["path"]) if el.get("fit_site")]
        refit = fit_paths.fit_muscle(muscle, {"knee": committed["knee"], "muscles": fresh}, osim, free)
        for a, b in zip(refit["path"], committed["muscles"][muscle]["path"], strict=True):
            assert a["body"] == b["body"]
            assert a["pos"] == pytest.approx(b["pos"], abs=2e-5)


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

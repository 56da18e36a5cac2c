"""The 14-DOF, 22-muscle leg model (osim-rl L2M2019's gait14dof22musc, rebuilt in MJCF)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import mujoco
import numpy as np

ASSET_DIR = Path(__file__).resolve().parent / "assets"
MODEL_XML = ASSET_DIR / "gait14dof22musc.xml"

# MJCF joints = OpenSim coordinates, in qpos order.
COORDINATES = (
    "pelvis_tx", "pelvis_ty", "pelvis_tz", "pelvis_tilt", "pelvis_list", "pelvis_rotation",
    "hip_flexion_r", "hip_adduction_r", "knee_angle_r", "ankle_angle_r",
    "hip_flexion_l", "hip_adduction_l", "knee_angle_l", "ankle_angle_l",
)  # fmt: skip
# OpenSim coordinates that are locked in the .osim (welds in the MJCF), with their values.
LOCKED_COORDINATES = {"hip_rotation_r": 0.0, "hip_rotation_l": 0.0, "lumbar_extension": -0.0872665}
MUSCLES_PER_LEG = (
    "abd", "add", "hamstrings", "bifemsh", "glut_max", "iliopsoas",
    "rect_fem", "vasti", "gastroc", "soleus", "tib_ant",
)  # fmt: skip
MUSCLES = tuple(f"{m}_{side}" for side in "rl" for m in MUSCLES_PER_LEG)  # actuator order
TOTAL_MASS = 75.1646  # kg, as the .osim
RESET_POSE = {"pelvis_ty": 0.94}  # L2M2019 reset: every other coordinate 0


def load_mj_model(path: str | Path = MODEL_XML) -> mujoco.MjModel:
    """Load the leg MJCF (``envs/assets/gait14dof22musc.xml`` by default)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"leg model not found: {path}")
    return mujoco.MjModel.from_xml_path(str(path))


def coordinates_to_qpos(mj_model: mujoco.MjModel, coords: Mapping[str, float]) -> np.ndarray:
    """Full qpos for OpenSim coordinate values (rad / m); unnamed coordinates take the reset pose.

    The MJCF's joints are the OpenSim coordinates with the same names and signs, and the knee's
    spline translations are folded into a fitted fixed hinge, so nothing else depends on them.
    Locked coordinates may be given only at their locked value.
    """
    values = dict.fromkeys(COORDINATES, 0.0)
    values.update(RESET_POSE)
    for name, value in coords.items():
        if name in LOCKED_COORDINATES:
            if not np.isclose(value, LOCKED_COORDINATES[name], atol=1e-9):
                raise ValueError(f"coordinate {name!r} is locked at {LOCKED_COORDINATES[name]} in the model")
            continue
        if name not in values:
            raise KeyError(f"unknown coordinate {name!r}; known: {', '.join(COORDINATES)}")
        values[name] = float(value)
    qpos = np.zeros(mj_model.nq)
    for name, value in values.items():
        qpos[mj_model.joint(name).qposadr[0]] = value
    return qpos

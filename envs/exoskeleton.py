"""A powered exoskeleton (``envs.patient_config.ExoConfig``) on the MJX leg, applied by ``L2M2019Env``.

Each actuated joint gets a torque actuator acting on its coordinate as a generalised force (an
equal and opposite torque on the two segments it joins). The command c in [-1, 1] asks for
c x peak torque; the torque moves towards it by at most ``torque_rate_limit`` x ctrl_dt per
control step and is held over the step. The target is the command plus a base (``assist_torque``):
``strength_assist_gain`` x the moment the patient's lost strength would add, plus
``moment_assist_gain`` x the moment the muscles make themselves (proportional myoelectric control).
Torques are reported with the clinical signs (positive in hip flexion, knee flexion and ankle
dorsiflexion), their mechanical power as torque x joint rate (positive when the exoskeleton does
work on the leg). The device's masses are added to the segments that carry them
(``added_masses``), distributed like each segment.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from envs.gait_reward import CLINICAL_SIGN, COORDINATE_OF
from envs.patient_config import ExoConfig

CLINICAL_JOINT = {"hip": "hip_flexion", "knee": "knee_flexion", "ankle": "ankle_dorsiflexion"}
JOINT_SEGMENTS = {"hip": ("pelvis", "thigh"), "knee": ("thigh", "shank"), "ankle": ("shank", "foot")}
SEGMENT_BODY = {"pelvis": "pelvis", "thigh": "femur_{side}", "shank": "tibia_{side}", "foot": "calcn_{side}"}


def coordinate(side: str, joint: str) -> str:
    """The leg model's coordinate an exo joint acts on (``hip_flexion_r``, ``knee_angle_r``, ...)."""
    return f"{COORDINATE_OF[CLINICAL_JOINT[joint]]}_{side}"


def added_masses(exo: ExoConfig) -> dict[str, float]:
    """{body name: kg} the exoskeleton adds: each segment a joint it actuates spans, on that side
    (the pelvis once)."""
    out: dict[str, float] = {}
    for side, joint in exo.actuators:
        for segment in JOINT_SEGMENTS[joint]:
            out[SEGMENT_BODY[segment].format(side=side)] = getattr(exo, f"mass_{segment}")
    return {body: kg for body, kg in out.items() if kg > 0}


def add_masses(mj_model, exo: ExoConfig) -> None:
    """Add ``added_masses`` to ``mj_model`` in place, each body's inertia scaled with its mass
    (centre of mass and radii of gyration kept), and recompute the model's derived constants."""
    import mujoco

    for name, kg in added_masses(exo).items():
        body = mj_model.body(name).id
        mass = float(mj_model.body_mass[body])
        mj_model.body_inertia[body] *= (mass + kg) / mass
        mj_model.body_mass[body] = mass + kg
    mujoco.mj_setConst(mj_model, mujoco.MjData(mj_model))


class ExoActuators(NamedTuple):
    """The exo torques of a model (NumPy, static under jit), in ``ExoConfig.actuators`` order."""

    names: tuple[str, ...]  # "hip_r", ...
    dof: np.ndarray  # [n] qvel address of each coordinate
    sign: np.ndarray  # [n] coordinate torque = sign x clinical torque
    peak: np.ndarray  # [n] N m
    rate_limit: float  # N m/s

    @classmethod
    def from_config(cls, exo: ExoConfig, mj_model) -> ExoActuators:
        acts = exo.actuators
        dof = [int(mj_model.joint(coordinate(s, j)).dofadr[0]) for s, j in acts]
        sign = [CLINICAL_SIGN[CLINICAL_JOINT[j]] for _, j in acts]
        peak = [exo.peak_torque(j) for _, j in acts]
        names = tuple(f"{j}_{s}" for s, j in acts)
        return cls(names, np.array(dof, np.int32), np.array(sign), np.array(peak), float(exo.torque_rate_limit))

    @property
    def size(self) -> int:
        return len(self.names)


def next_torque(exo: ExoActuators, torque: jnp.ndarray, command: jnp.ndarray, dt: float,
                assist: jnp.ndarray | float = 0.0) -> jnp.ndarray:  # fmt: skip
    """[n] clinical torques after one control step: towards ``assist`` (N m) + ``command`` [-1, 1]
    x peak, within +/- peak, rate-limited."""
    target = jnp.clip(assist + jnp.clip(command, -1.0, 1.0) * exo.peak, -exo.peak, exo.peak)
    step = exo.rate_limit * dt
    return torque + jnp.clip(target - torque, -step, step)


def assist_torque(exo: ExoActuators, actuator_moment: jnp.ndarray, tension: jnp.ndarray,
                  weight: np.ndarray) -> jnp.ndarray:  # fmt: skip
    """[n] clinical torques of a muscle-moment base at a state: the muscles' generalised forces
    (moment [nu, nv]^T x -tension, the MJCF's gain of -1) scaled per muscle by ``weight``, on the
    exo's coordinates. ``weight`` = (1 - s) / s restores a patient's lost strength s; a constant g
    adds g x the muscles' own moment (proportional myoelectric control)."""
    qfrc = actuator_moment.T @ (-tension * weight)
    return exo.sign * qfrc[exo.dof]


def generalized_force(exo: ExoActuators, torque: jnp.ndarray, nv: int) -> jnp.ndarray:
    """[nv] the torques as generalised forces on the model's coordinates."""
    return jnp.zeros(nv, torque.dtype).at[exo.dof].add(exo.sign * torque)


def power(exo: ExoActuators, torque: jnp.ndarray, qvel: jnp.ndarray) -> jnp.ndarray:
    """[n] mechanical power (W) of each exo torque at the joint rates of ``qvel``."""
    return exo.sign * torque * qvel[exo.dof]

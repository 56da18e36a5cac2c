"""Fidelity of the MJCF leg against OpenSim: geometry at reference poses, dynamics replays.

- ``geometry_errors``: MTU length and moment-arm errors at the 4 reference poses of
  ``gait14dof22musc.json`` (moment arm = -dL/dq, OpenSim's sign).
- ``replay_errors``: OpenSim's L2M2019Env response to fixed excitation patterns from the reset
  pose (``tests/data/opensim_rollouts.json``) replayed through the model; joint-angle RMSE over
  the first 0.5 s against the frozen-pose baseline (predicting that nothing moves).

``python -m envs.model.fidelity`` prints both tables (native MuJoCo, float64).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import mujoco
import numpy as np

from envs.leg_model import COORDINATES, coordinates_to_qpos, load_mj_model
from envs.model.fit_paths import tendon_jacobian
from envs.model.osim_reference import load_reference

ROLLOUTS_JSON = Path(__file__).resolve().parents[2] / "tests" / "data" / "opensim_rollouts.json"
ANGLE_COORDINATES = tuple(c for c in COORDINATES if c not in ("pelvis_tx", "pelvis_ty", "pelvis_tz"))
# Layout of opensim_rollouts.json "coords": joint -> coordinate values in .osim order.
_ROLLOUT_JOINT_COORDS = {
    "ground_pelvis": ("pelvis_tilt", "pelvis_list", "pelvis_rotation", "pelvis_tx", "pelvis_ty", "pelvis_tz"),
    "hip_r": ("hip_flexion_r", "hip_adduction_r", "hip_rotation_r"),
    "knee_r": ("knee_angle_r",),
    "ankle_r": ("ankle_angle_r",),
    "hip_l": ("hip_flexion_l", "hip_adduction_l", "hip_rotation_l"),
    "knee_l": ("knee_angle_l",),
    "ankle_l": ("ankle_angle_l",),
}
# osim-rl action order (per leg HAB, HAD, HFL, GLU, HAM, RF, VAS, BFSH, GAS, SOL, TA) -> MJCF muscles.
L2M_ACTION_MUSCLES = (
    "abd", "add", "iliopsoas", "glut_max", "hamstrings", "rect_fem", "vasti", "bifemsh",
    "gastroc", "soleus", "tib_ant",
)  # fmt: skip
REPLAY_SECONDS = 0.5
# Index of each foot's upward GRF (in body weights) in L2M2019's 97-value body observation.
GRF_UP_OBS_INDEX = {"r": 9 + 2, "l": 9 + 44 + 2}


def action_to_excitation_index(mj_model: mujoco.MjModel) -> np.ndarray:
    """Index array e such that excitation[muscle j] = action[e[j]] (osim-rl order -> actuators)."""
    order = [f"{m}_{side}" for side in "rl" for m in L2M_ACTION_MUSCLES]
    return np.array([order.index(mj_model.actuator(j).name) for j in range(mj_model.nu)])


def geometry_errors(mj_model: mujoco.MjModel | None = None) -> dict:
    """Per pose and muscle: relative MTU length error and moment-arm errors (m)."""
    m = mj_model if mj_model is not None else load_mj_model()
    d = mujoco.MjData(m)
    poses = load_reference()["reference_kinematics_opensim_4_6"]["poses"]
    out = {}
    for pose, ref in poses.items():
        coords = {k: v for k, v in ref["coordinates_rad"].items() if k in COORDINATES}
        d.qpos[:] = coordinates_to_qpos(m, coords)
        mujoco.mj_fwdPosition(m, d)
        jac = tendon_jacobian(m, d)
        rows = {}
        for muscle, length in ref["mtu_length"].items():
            t = m.tendon(muscle).id
            arms = {c: (-jac[t, m.joint(c).dofadr[0]], ma) for c, ma in ref["moment_arms"][muscle].items()}
            rows[muscle] = {
                "length": float(d.ten_length[t]),
                "length_ref": length,
                "length_rel_error": float(d.ten_length[t] / length - 1.0),
                "moment_arm_errors": {c: float(a - b) for c, (a, b) in arms.items()},
            }
        out[pose] = rows
    return out


def geometry_summary(errors: dict) -> dict:
    length = [abs(r["length_rel_error"]) for p in errors.values() for r in p.values()]
    arms = [e for p in errors.values() for r in p.values() for e in r["moment_arm_errors"].values()]
    return {
        "max_length_error_pct": 100 * max(length),
        "moment_arm_rms_mm": 1000 * float(np.sqrt(np.mean(np.square(arms)))),
        "moment_arm_max_mm": 1000 * float(np.max(np.abs(arms))),
    }


def load_rollouts(path: str | Path = ROLLOUTS_JSON) -> dict:
    with open(path) as f:
        return json.load(f)


def rollout_coordinates(rollout: dict) -> np.ndarray:
    """[T+1, len(COORDINATES)] OpenSim coordinates at reset and after each control step."""
    out = []
    for frame in rollout["coords"]:
        values = {}
        for joint, names in _ROLLOUT_JOINT_COORDS.items():
            values.update(zip(names, frame[joint], strict=True))
        out.append([values[c] for c in COORDINATES])
    return np.array(out)


def replay_native(
    mj_model: mujoco.MjModel, actions: np.ndarray, n_steps: int, control_dt: float = 0.01
) -> tuple[np.ndarray, np.ndarray]:
    """Native-MuJoCo replay of osim-rl-order actions.

    Returns coordinates [T+1, nq] and vertical GRF per foot in body weights [T+1, 2] (right,
    left), at reset and after each control step.
    """
    from envs.physics import NativeLegPhysics

    physics = NativeLegPhysics(mj_model)
    physics.reset(coordinates_to_qpos(mj_model, {}))
    index = action_to_excitation_index(mj_model)
    n_sub = round(control_dt / physics.sim_dt)
    bw = load_reference()["l2m2019env_reference"]["bodyweight_N"]
    qpos = [physics.data.qpos.copy()]
    grf = [physics.contact_forces().normal]
    for t in range(n_steps):
        physics.step(np.clip(actions[t], 0.0, 1.0)[index], n_sub)
        qpos.append(physics.data.qpos.copy())
        grf.append(physics.contact_forces().normal)
    grf = np.array(grf)
    return np.array(qpos), np.stack([grf[:, :3].sum(1), grf[:, 3:].sum(1)], axis=1) / bw


def replay_mjx(physics, actions: np.ndarray, control_dt: float = 0.01):
    """MJX replay of several patterns at once: actions [P, T, 22] (osim-rl order) -> qpos [P, T+1, nq].

    Returns (trajectories, compiled) so callers can inspect the compiled program.
    """
    import jax
    import jax.numpy as jnp

    m = physics.mj_model
    index = action_to_excitation_index(m)
    n_sub = round(control_dt / physics.sim_dt)
    init = jax.jit(physics.init)(coordinates_to_qpos(m, {}))

    def one(excitations):
        def body(state, e):
            state = physics.step(state, e, n_sub)
            return state, state.data.qpos

        _, qpos = jax.lax.scan(body, init, excitations)
        return jnp.concatenate([init.data.qpos[None], qpos])

    excitations = jnp.asarray(np.clip(actions, 0.0, 1.0)[..., index], dtype=init.data.qpos.dtype)
    compiled = jax.jit(jax.vmap(one)).lower(excitations).compile()
    return np.asarray(compiled(excitations)), compiled


def replay_errors(simulated: dict[str, np.ndarray], rollouts: dict | None = None, grf: dict | None = None) -> dict:
    """Joint-angle RMSE (deg) of simulated coordinate trajectories vs OpenSim, and vs frozen pose.

    simulated: pattern -> [T+1, len(COORDINATES)] (reset pose first); grf (optional): pattern ->
    [T+1, 2] vertical GRF per foot in body weights.
    """
    rollouts = rollouts or load_rollouts()
    angle_cols = [COORDINATES.index(c) for c in ANGLE_COORDINATES]
    out = {}
    for r in rollouts["rollouts"]:
        n = round(REPLAY_SECONDS / r["dt"])
        ref = rollout_coordinates(r)[1 : n + 1][:, angle_cols]
        sim = simulated[r["pattern"]][1 : n + 1][:, angle_cols]
        frozen = rollout_coordinates(r)[0][angle_cols]
        model_rmse = np.degrees(np.sqrt(np.mean((sim - ref) ** 2)))
        frozen_rmse = np.degrees(np.sqrt(np.mean((frozen - ref) ** 2)))
        per_joint = np.degrees(np.sqrt(np.mean((sim - ref) ** 2, axis=0)))
        height = COORDINATES.index("pelvis_ty")
        out[r["pattern"]] = {
            "model_rmse_deg": float(model_rmse),
            "frozen_rmse_deg": float(frozen_rmse),
            "ratio": float(model_rmse / frozen_rmse),
            "per_joint_rmse_deg": dict(zip(ANGLE_COORDINATES, map(float, per_joint), strict=True)),
            "pelvis_height_rmse_mm": float(
                1000 * _rms(simulated[r["pattern"]][1 : n + 1, height] - rollout_coordinates(r)[1 : n + 1, height])
            ),
        }
        if grf is not None:
            body_obs = np.asarray(r["body_obs"])[: n + 1]
            ref_grf = body_obs[:, [GRF_UP_OBS_INDEX["r"], GRF_UP_OBS_INDEX["l"]]]
            out[r["pattern"]]["vertical_grf_rmse_bw"] = float(_rms(grf[r["pattern"]][: n + 1] - ref_grf))
            out[r["pattern"]]["vertical_grf_mean_bw"] = float(grf[r["pattern"]][: n + 1].sum(1).mean())
            out[r["pattern"]]["vertical_grf_mean_bw_opensim"] = float(ref_grf.sum(1).mean())
    return out


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def replay_all_native(
    mj_model: mujoco.MjModel | None = None, rollouts: dict | None = None
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Native replays of every pattern: (coordinates, vertical GRF) per pattern."""
    m = mj_model if mj_model is not None else load_mj_model()
    rollouts = rollouts or load_rollouts()
    coords, grf = {}, {}
    for r in rollouts["rollouts"]:
        n = round(REPLAY_SECONDS / r["dt"])
        coords[r["pattern"]], grf[r["pattern"]] = replay_native(m, np.asarray(r["actions"]), n, r["dt"])
    return coords, grf


def quiet_standing(mj_model: mujoco.MjModel | None = None) -> dict:
    """Forces at the L2M2019 reset state (feet 2.4 cm in the floor) vs OpenSim's reset record."""
    from envs.physics import NativeLegPhysics

    m = mj_model if mj_model is not None else load_mj_model()
    ref = load_reference()["l2m2019env_reference"]
    physics = NativeLegPhysics(m)
    physics.reset(coordinates_to_qpos(m, {}))
    normal = physics.contact_forces().normal
    bw = ref["bodyweight_N"]
    return {
        "reset_grf_per_foot_bw": [float(normal[:3].sum() / bw), float(normal[3:].sum() / bw)],
        "reset_grf_per_foot_bw_opensim": float(ref["obs_body_97_at_reset"][GRF_UP_OBS_INDEX["r"]]),
        "reset_heel_force_n": float(normal[0]),
        "reset_heel_force_n_opensim": ref["foot_r_record_at_reset_N"]["calcn_r_force_y"],
        "reset_toes_force_n": float(normal[1:3].sum()),
        "reset_toes_force_n_opensim": ref["foot_r_record_at_reset_N"]["toes_r_force_y_sum_of_2_spheres"],
    }


TARGETS = {"max_length_error_pct": 2.0, "moment_arm_rms_mm": 5.0, "mean_replay_ratio": 0.30}


def report(mj_model: mujoco.MjModel | None = None) -> dict:
    """All fidelity figures of the model (native MuJoCo, float64) and whether targets are met."""
    m = mj_model if mj_model is not None else load_mj_model()
    geometry = geometry_summary(geometry_errors(m))
    coords, grf = replay_all_native(m)
    replay = replay_errors(coords, grf=grf)
    mean_ratio = float(np.mean([r["ratio"] for r in replay.values()]))
    met = (
        geometry["max_length_error_pct"] <= TARGETS["max_length_error_pct"]
        and geometry["moment_arm_rms_mm"] <= TARGETS["moment_arm_rms_mm"]
        and mean_ratio <= TARGETS["mean_replay_ratio"]
    )
    return {
        "targets": TARGETS,
        "geometry": geometry,
        "replay": replay,
        "mean_replay_ratio": mean_ratio,
        "quiet_standing": quiet_standing(m),
        "targets_met": bool(met),
    }


def print_report(rep: dict) -> None:
    g, t = rep["geometry"], rep["targets"]
    print("Geometry at the 4 OpenSim reference poses (22 muscles):")
    print(f"  max MTU length error  {g['max_length_error_pct']:.2f} %   (target <= {t['max_length_error_pct']} %)")
    print(f"  moment-arm RMS error  {g['moment_arm_rms_mm']:.2f} mm  (target <= {t['moment_arm_rms_mm']} mm;"
          f" max {g['moment_arm_max_mm']:.2f} mm)")  # fmt: skip
    print(f"Dynamics: joint-angle RMSE over the first {REPLAY_SECONDS} s of OpenSim's L2M2019Env replays:")
    print("  pattern           model    frozen pose   ratio   pelvis height RMSE   vertical GRF RMSE  "
          "mean GRF (OpenSim)")  # fmt: skip
    for pattern, r in rep["replay"].items():
        print(f"  {pattern:16s} {r['model_rmse_deg']:5.2f} deg  {r['frozen_rmse_deg']:6.2f} deg   "
              f"{r['ratio']:.3f}   {r['pelvis_height_rmse_mm']:6.1f} mm           {r['vertical_grf_rmse_bw']:.3f} BW"
              f"       {r['vertical_grf_mean_bw']:.3f} ({r['vertical_grf_mean_bw_opensim']:.3f}) BW")  # fmt: skip
    print(f"  mean ratio {rep['mean_replay_ratio']:.3f} (target <= {t['mean_replay_ratio']})")
    q = rep["quiet_standing"]
    print(f"Quiet standing: reset GRF per foot {q['reset_grf_per_foot_bw'][0]:.4f} BW "
          f"(OpenSim {q['reset_grf_per_foot_bw_opensim']:.4f}); heel {q['reset_heel_force_n']:.1f} N "
          f"(OpenSim {q['reset_heel_force_n_opensim']:.1f})")  # fmt: skip
    print("targets met" if rep["targets_met"] else "TARGETS MISSED")


def main() -> int:
    rep = report()
    print_report(rep)
    return 0 if rep["targets_met"] else 1


if __name__ == "__main__":
    sys.exit(main())

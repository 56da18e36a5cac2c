"""Where this sim and OpenSim part, from the same states (issue 31 section 3).

``atsd3 opensim`` runs one controller in both sims from the same start; the closed loops part within
a second or two, and from then on the two episodes cannot be compared step by step. This script
compares the sims from the same *states* instead, along OpenSim's own walking:

1. a run's whole controller (``load_policy``) walks in osim-rl's L2M2019Env (as ``atsd3 opensim``'s
   episode k: the same perturbed start), and at every 10 ms step the worker reports its whole state
   (every coordinate's value, speed and acceleration, each muscle's activation, fibre length and tendon
   force, each foot's Hunt-Crossley force) and the excitations it was given;
2. at every ``--stride``-th step this project's physics (native MuJoCo and NumPy force laws, float64,
   the same equations as the MJX env) is put in OpenSim's state and compared with it:

   - **at the state:** tendon forces, each foot's contact force, the coordinates' accelerations;
   - **open loop from the state:** OpenSim's next excitations for k steps (``--horizons``), the joint
     angles after k steps against OpenSim's, and against what holding the state's speeds would give.

``--sim-dt`` repeats the comparison with finer physics steps (same model otherwise), which separates
what the 1 ms step costs from what the force laws themselves do. ``--opensim-accuracy`` measures
OpenSim against itself the same way: a second worker at that integrator accuracy (L2M2019Env's is
5e-5) is put in each state (``set_state``, its integrator started afresh) and rolled open loop with
the same excitations, so the sims' gap can be set beside OpenSim's own integration error.

    python benchmarks/sim_step_agreement.py --run benchmarks/results/walk3d --seconds 4 \\
        --json benchmarks/results/sim_step_agreement_walk3d.json

Prints a table per physics step and writes the figures (and OpenSim's fall time) to ``--json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from unittest import mock

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import envs.physics  # noqa: E402
from atsd3_jax.analysis.opensim import EPISODE_SEED, OpenSimEnv, _policy_actor  # noqa: E402
from atsd3_jax.analysis.records import write_json  # noqa: E402
from envs.leg_model import COORDINATES, MUSCLE_PATHS, MUSCLES, PLANAR_LOCKED_COORDINATES, joint_names, load_mj_model  # noqa: E402
from envs.model.fidelity import action_to_excitation_index  # noqa: E402
from envs.model.fit_paths import tendon_jacobian  # noqa: E402

ANGLES = tuple(c for c in COORDINATES if c not in ("pelvis_tx", "pelvis_ty", "pelvis_tz"))
# OpenSim's ground frame (x forward, y up, z right) in this project's world (x forward, y left, z up)
GROUND_TO_WORLD = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
FOOT_BODIES = {"foot_r": ("calcn_r", "toes_r"), "foot_l": ("calcn_l", "toes_l")}


def opensim_episode(policy, episode: int, seconds: float, log) -> dict:
    """OpenSim's episode ``episode`` under ``policy``: per step the probed state before it and the
    excitations (osim-rl order, clipped) it got; ends at the fall or after ``seconds``."""
    import jax

    from atsd3_jax.analysis.evaluation import gait_env

    config = policy.config.env
    env = gait_env(policy)
    starts = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(EPISODE_SEED), episode + 1))
    start_q = np.asarray(env.coordinates(starts.data.qpos[episode]))
    start_v = np.asarray(env.coordinates(starts.data.qvel[episode]))
    locked = set(PLANAR_LOCKED_COORDINATES) if config.model != "3d" else set()
    free = [c for c in COORDINATES if c not in locked]
    steps = round(seconds / env.dt)
    start, act = _policy_actor(policy, episode + 1, EPISODE_SEED)
    states, actions = [], []
    wall = time.perf_counter()
    with OpenSimEnv(config.model, config.init_pose, config.difficulty) as sim:
        values = {c: float(start_q[COORDINATES.index(c)]) for c in free}
        speeds = {c: float(start_v[COORDINATES.index(c)]) for c in free}
        reply = sim.reset(values, speeds, seed=episode, probe=True)
        start(episode)
        fell = None
        for t in range(steps):
            action = np.clip(act(reply["obs"]), 0.0, 1.0)
            states.append({**reply["probe"], "obs": reply["obs"]})
            actions.append(action)
            reply = sim.step(action, probe=True)
            if reply["pelvis"][1] < config.termination_height:
                fell = (t + 1) * env.dt
                break
            if reply["done"]:
                break
        states.append({**reply["probe"], "obs": reply["obs"]})
    log(f"OpenSim episode {episode}: {len(actions)} steps ({f'fell at {fell:.2f} s' if fell else 'up'}), "
        f"{time.perf_counter() - wall:.0f} s")  # fmt: skip
    return {"states": states, "actions": np.asarray(actions), "fell_s": fell, "dt": env.dt, "model": config.model}


KNEE_FIT: tuple[float, float] | None = None  # --knee-fit: the knee hinge refitted over this range (deg)


def knee_refitted_model(model: str, muscle_paths: str):
    """The leg with ``muscle_paths``' fit but the knee hinge's anchor fitted over ``KNEE_FIT`` alone."""
    import mujoco

    from envs.model import build_mjcf, fit_paths
    from envs.model.osim_reference import OsimModel

    path_fit = json.loads(build_mjcf.PATH_FITS[muscle_paths].read_text())
    path_fit["knee"] = {**path_fit["knee"], **fit_paths.fit_knee(OsimModel(), KNEE_FIT)}
    return mujoco.MjModel.from_xml_string(build_mjcf.build(path_fit=path_fit, model=model))


class OurPhysics:
    """This project's native physics (float64) put in an OpenSim state."""

    def __init__(self, model: str, sim_dt: float, muscle_paths: str = "full_range"):
        from envs.physics import NativeLegPhysics

        if KNEE_FIT:
            mj_model = knee_refitted_model(model, muscle_paths)
        else:
            mj_model = load_mj_model(model=model, muscle_paths=muscle_paths)
        mj_model.opt.timestep = sim_dt
        self.physics = NativeLegPhysics(mj_model)
        self.joints = joint_names(mj_model)
        self.excitation_index = action_to_excitation_index(mj_model)
        self.sim_dt = sim_dt

    def set_state(self, probe: dict) -> None:
        import mujoco

        from envs.muscles import MuscleState

        p, m, d = self.physics, self.physics.mj_model, self.physics.data
        mujoco.mj_resetData(m, d)
        d.qpos[:] = [probe["q"][j] for j in self.joints]
        d.qvel[:] = [probe["u"][j] for j in self.joints]
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fwdVelocity(m, d)
        # OpenSim's tendon length, not its fibre length: the muscle-tendon lengths of the two models differ
        # by millimetres (up to 1.4 %, RESULTS issue 2), which a stiff tendon turns into hundreds of newtons
        tendon = np.array([probe["tendon_length"][n] for n in MUSCLES])
        along = np.maximum(np.asarray(d.ten_length) - tendon, 1e-4)  # the fibre's length along the tendon
        fiber = np.sqrt(along**2 + np.asarray(p.params.muscle.parallelogram_height) ** 2)
        p.muscle = MuscleState(np.array([probe["activation"][n] for n in MUSCLES]), fiber)
        self.mtu_length = np.asarray(d.ten_length).copy()

    def opensim_contact(self, probe: dict) -> np.ndarray:
        """OpenSim's Hunt-Crossley forces on the foot bodies as MuJoCo's xfrc_applied [nbody, 6] (world,
        torque about each body's centre of mass; OpenSim's is about the body's origin)."""
        m, d = self.physics.mj_model, self.physics.data
        xfrc = np.zeros((m.nbody, 6))
        for foot, bodies in FOOT_BODIES.items():
            for body in bodies:
                values = np.asarray(probe["feet"][foot][body])
                b = m.body(body).id
                force = GROUND_TO_WORLD @ values[:3]
                xfrc[b, :3] = force
                xfrc[b, 3:] = GROUND_TO_WORLD @ values[3:] - np.cross(d.xipos[b] - d.xpos[b], force)
        return xfrc

    def at_state(self, excitation: np.ndarray, probe: dict) -> dict:
        """At the state set: tendon forces [22], each foot's contact force [2, 3] (world), qacc by joint,
        and qacc with OpenSim's contact forces in place of this project's."""
        import mujoco

        from envs.physics import force_laws

        p, m, d = self.physics, self.physics.mj_model, self.physics.data
        f = force_laws(p.params, p.kinematics(), p.muscle, excitation, self.sim_dt, np, p.solve_m)
        feet = np.zeros((2, 3))
        np.add.at(feet, np.asarray(p.params.contact.foot), f.contact.force)
        theirs = self.opensim_contact(probe)
        qacc = {}
        for name, xfrc in (("ours", f.xfrc_applied), ("opensim_contact", theirs)):
            d.ctrl[:] = f.tension
            d.xfrc_applied[:] = xfrc
            d.qfrc_applied[:] = f.qfrc_applied
            mujoco.mj_forward(m, d)
            qacc[name] = dict(zip(self.joints, d.qacc.copy(), strict=True))
        return {"tendon_force": np.asarray(f.tension).copy(), "feet": feet, "qacc": qacc["ours"],
                "qacc_opensim_contact": qacc["opensim_contact"]}  # fmt: skip

    def roll(self, excitations: np.ndarray, arm_correction: np.ndarray | None = None) -> list[dict]:
        """Coordinates after each control step of ``excitations`` [k, 22] (osim-rl order).
        ``arm_correction`` [22, nv]: moment arms added to this model's (OpenSim's minus this model's at
        the start, so the muscles' generalised forces are OpenSim's there)."""
        import mujoco

        from envs.physics import force_laws

        p, m, d = self.physics, self.physics.mj_model, self.physics.data
        n_sub = round(0.01 / self.sim_dt)
        out = []
        for action in excitations:
            excitation = action[self.excitation_index]
            if arm_correction is None:
                p.step(excitation, n_sub)
            else:
                for _ in range(n_sub):  # NativeLegPhysics.substep with the corrected muscles' generalised force
                    mujoco.mj_step1(m, d)
                    f = force_laws(p.params, p.kinematics(), p.muscle, excitation, self.sim_dt, np, p.solve_m)
                    d.ctrl[:] = f.tension
                    d.xfrc_applied[:] = f.xfrc_applied
                    d.qfrc_applied[:] = f.qfrc_applied + arm_correction.T @ f.tension
                    mujoco.mj_step2(m, d)
                    p.muscle = f.muscle
            out.append(dict(zip(self.joints, d.qpos.copy(), strict=True)))
        return out


def compare(episode: dict, sim_dt: float, stride: int, horizons: list[int], explicit_friction: bool = False,
            muscle_paths: str = "full_range") -> dict:  # fmt: skip
    """The figures of the module docstring for one physics step, over every ``stride``-th state."""
    if explicit_friction:  # Simbody's friction law as it stands, without the implicit factor over the step
        with mock.patch.object(envs.physics, "tangential_mobility", lambda *args: None):
            return compare(episode, sim_dt, stride, horizons, False, muscle_paths) | {"explicit_friction": True}
    ours = OurPhysics(episode["model"], sim_dt, muscle_paths)
    states, actions = episode["states"], episode["actions"]
    angles = [c for c in ANGLES if c in ours.joints]
    n = len(actions)
    tendon_err, tendon_ref, foot_err, foot_ref, acc_err, acc_ref, mtu_err = [], [], [], [], [], [], []
    acc_err_their_contact = []
    drift = {k: [] for k in horizons}
    frozen = {k: [] for k in horizons}
    for t in range(0, n, stride):
        probe = states[t]
        ours.set_state(probe)
        at = ours.at_state(actions[t][ours.excitation_index], probe)
        theirs_tendon = np.array([probe["tendon_force"][m] for m in MUSCLES])
        tendon_err.append(at["tendon_force"] - theirs_tendon)
        mtu_err.append(ours.mtu_length - np.array([probe["mtu_length"][m] for m in MUSCLES]))
        tendon_ref.append(theirs_tendon)
        theirs_feet = np.stack([-GROUND_TO_WORLD @ np.array(probe["feet"][f]["ground"][:3]) for f in FOOT_BODIES])
        foot_err.append(at["feet"] - theirs_feet)
        foot_ref.append(theirs_feet)
        acc_err.append([at["qacc"][c] - probe["udot"][c] for c in angles])
        acc_ref.append([probe["udot"][c] for c in angles])
        acc_err_their_contact.append([at["qacc_opensim_contact"][c] - probe["udot"][c] for c in angles])
        k_max = min(max(horizons), n - t)
        rolled = ours.roll(actions[t : t + k_max])
        for k in horizons:
            if k <= k_max:
                later = states[t + k]
                drift[k].append([rolled[k - 1][c] - later["q"][c] for c in angles])
                frozen[k].append([probe["q"][c] + k * 0.01 * probe["u"][c] - later["q"][c] for c in angles])
    tendon_err, tendon_ref = np.array(tendon_err), np.array(tendon_ref)
    foot_err, foot_ref = np.array(foot_err), np.array(foot_ref)
    acc_err, acc_ref, acc_err_their_contact = np.array(acc_err), np.array(acc_ref), np.array(acc_err_their_contact)

    def rms(x, axis=None):
        return np.sqrt(np.mean(np.square(x), axis=axis))

    loaded = np.abs(foot_ref[..., 2]) > 50.0  # the foot carries more than 50 N
    return {
        "sim_dt": sim_dt,
        "explicit_friction": explicit_friction,
        "muscle_paths": muscle_paths,
        "states": len(tendon_err),
        "mtu_length_rms_error_mm": dict(zip(MUSCLES, map(float, 1e3 * rms(np.array(mtu_err), 0)), strict=True)),
        "tendon_force_rms_error_n": dict(zip(MUSCLES, map(float, rms(tendon_err, 0)), strict=True)),
        "tendon_force_rms_n": dict(zip(MUSCLES, map(float, rms(tendon_ref, 0)), strict=True)),
        "tendon_force_rel_error": float(rms(tendon_err) / rms(tendon_ref)),
        "foot_force_rms_error_n": {axis: float(rms(foot_err[..., i])) for i, axis in enumerate("xyz")},
        "foot_force_rms_n": {axis: float(rms(foot_ref[..., i])) for i, axis in enumerate("xyz")},
        "foot_vertical_rel_error_loaded": float(rms(foot_err[..., 2][loaded]) / rms(foot_ref[..., 2][loaded])),
        "qacc_rms_error": dict(zip(angles, map(float, rms(acc_err, 0)), strict=True)),
        "qacc_rms": dict(zip(angles, map(float, rms(acc_ref, 0)), strict=True)),
        "qacc_rel_error": float(rms(acc_err) / rms(acc_ref)),
        "qacc_rms_error_opensim_contact": dict(zip(angles, map(float, rms(acc_err_their_contact, 0)), strict=True)),
        "qacc_rel_error_opensim_contact": float(rms(acc_err_their_contact) / rms(acc_ref)),
        "open_loop_deg": {
            k: {
                "rms": float(np.degrees(rms(np.array(v)))),
                "by_coordinate": dict(zip(angles, map(float, np.degrees(rms(np.array(v), 0))), strict=True)),
                "frozen_speed_rms": float(np.degrees(rms(np.array(frozen[k])))),
            }
            for k, v in drift.items()
            if v
        },
    }


def compare_opensim(episode: dict, accuracy: float, stride: int, horizons: list[int], policy) -> dict:
    """OpenSim at ``accuracy``, restarted in each ``stride``-th state of ``episode``, rolled open loop
    with its excitations: the joint-angle RMSE after k steps against the episode's own."""
    config = policy.config.env
    states, actions = episode["states"], episode["actions"]
    n = len(actions)
    drift = {k: [] for k in horizons}
    wall = time.perf_counter()
    with OpenSimEnv(config.model, config.init_pose, config.difficulty, integrator_accuracy=accuracy) as sim:
        angles = [c for c in ANGLES if c in states[0]["q"]]
        sim.reset({}, {})
        for t in range(0, n, stride):
            sim.set_state(states[t]["y"], states[t]["time"])
            k_max = min(max(horizons), n - t)
            rolled = [sim.step(actions[t + i], probe=True)["probe"] for i in range(k_max)]
            for k in horizons:
                if k <= k_max:
                    drift[k].append([rolled[k - 1]["q"][c] - states[t + k]["q"][c] for c in angles])
    rms = lambda x: float(np.degrees(np.sqrt(np.mean(np.square(x)))))  # noqa: E731
    return {"integrator_accuracy": accuracy, "states": len(range(0, n, stride)), "wall_s": time.perf_counter() - wall,
            "open_loop_deg": {k: rms(v) for k, v in drift.items() if v}}  # fmt: skip


def compare_generalised_forces(episode: dict, stride: int, policy, horizons: list[int],
                               muscle_paths: str = "full_range") -> dict:  # fmt: skip
    """In every ``stride``-th state, the generalised forces of the equations of motion, this project's
    against OpenSim's (N m, RMS over the states, by coordinate):

    - ``muscles``: sum of moment arm x tendon force, the same tendon forces in both (the tendon
      Jacobian here, ``computeMomentArm`` there);
    - ``inertia``: (M here - M there) times OpenSim's accelerations;
    - ``inertial_forces``: the velocity-dependent terms (Coriolis, centrifugal, gyroscopic);
    - ``contact``: this project's Hunt-Crossley forces against OpenSim's, through this model's Jacobians;
    - ``total``: M here times (the accelerations here - OpenSim's);

    and the open loop from each of those states (as ``compare``'s, 1 ms) with this model's moment arms
    and with OpenSim's (this model's plus the difference at the start, held over the roll), which says
    how much of the sims' parting the muscle paths make.
    """
    import mujoco

    config = policy.config.env
    ours = OurPhysics(episode["model"], 0.001, muscle_paths=muscle_paths)
    m, d = ours.physics.mj_model, ours.physics.data
    joints = [c for c in ANGLES if c in ours.joints and not c.startswith("pelvis")]
    angles = [c for c in ANGLES if c in ours.joints]
    coords = [c for c in COORDINATES if c in ours.joints]
    dof = [m.joint(c).dofadr[0] for c in joints]
    qdof = [m.joint(c).dofadr[0] for c in coords]
    adof = [m.joint(c).dofadr[0] for c in angles]
    terms = {k: [] for k in ("muscles", "inertia", "inertial_forces", "contact", "total")}
    arm_err, torque_ref = [], []
    drift = {"this model's": {k: [] for k in horizons}, "OpenSim's": {k: [] for k in horizons}}
    states, actions = episode["states"], episode["actions"]
    with OpenSimEnv(config.model, config.init_pose, config.difficulty) as sim:
        sim.reset({}, {})
        for t in range(0, len(episode["actions"]), stride):
            probe = episode["states"][t]
            sim.set_state(probe["y"], probe["time"])
            arms = sim.moment_arms(angles)
            dyn = sim.dynamics()
            theirs = np.array([[arms[mu][c] for c in joints] for mu in MUSCLES])  # [22, joints]
            their_all = np.array([[arms[mu][c] for c in angles] for mu in MUSCLES])
            ours.set_state(probe)
            at = ours.at_state(episode["actions"][t][ours.excitation_index], probe)  # leaves the state current
            jac = tendon_jacobian(m, d)
            mine = -jac[[m.actuator_trnid[j, 0] for j in range(m.nu)]][:, dof]  # moment arm = -dL/dq
            force = np.array([probe["tendon_force"][mu] for mu in MUSCLES])
            arm_err.append(mine - theirs)
            torque_ref.append(force @ theirs)
            terms["muscles"].append(force @ mine - force @ theirs)
            mass = np.zeros((m.nv, m.nv))
            mujoco.mj_fullM(m, d, mass)
            ui = [dyn["u_index"][c] for c in coords]
            their_mass = np.asarray(dyn["mass_matrix"])[np.ix_(ui, ui)]
            udot = np.array([probe["udot"][c] for c in coords])
            rows = [coords.index(c) for c in joints]
            terms["inertia"].append(((mass[np.ix_(qdof, qdof)] - their_mass) @ udot)[rows])
            bias, gravity = np.zeros(m.nv), np.zeros(m.nv)
            mujoco.mj_rne(m, d, 0, bias)
            qvel = d.qvel.copy()
            d.qvel[:] = 0.0
            mujoco.mj_fwdVelocity(m, d)  # rne reads the velocity stage's cvel and cdof_dot
            mujoco.mj_rne(m, d, 0, gravity)
            d.qvel[:] = qvel
            mujoco.mj_fwdVelocity(m, d)
            their_inertial = np.asarray(dyn["inertial_forces"])[ui]
            terms["inertial_forces"].append(((bias - gravity)[qdof] - their_inertial)[rows])
            ours_qacc = np.array([at["qacc"][c] for c in coords])
            their_contact_qacc = np.array([at["qacc_opensim_contact"][c] for c in coords])
            terms["contact"].append((mass[np.ix_(qdof, qdof)] @ (ours_qacc - their_contact_qacc))[rows])
            terms["total"].append((mass[np.ix_(qdof, qdof)] @ (ours_qacc - udot))[rows])
            correction = np.zeros((m.nu, m.nv))
            correction[:, adof] = their_all + jac[[m.actuator_trnid[j, 0] for j in range(m.nu)]][:, adof]
            k_max = min(max(horizons), len(actions) - t)
            for arms_used, extra in (("this model's", None), ("OpenSim's", correction)):
                ours.set_state(probe)
                rolled = ours.roll(actions[t : t + k_max], extra)
                for k in horizons:
                    if k <= k_max:
                        drift[arms_used][k].append([rolled[k - 1][c] - states[t + k]["q"][c] for c in angles])
    arm_err, torque_ref = np.array(arm_err), np.array(torque_ref)
    rms = lambda x: np.sqrt(np.mean(np.square(x), axis=0))  # noqa: E731
    worst = np.unravel_index(np.argsort(-rms(arm_err), axis=None)[:6], arm_err.shape[1:])
    return {
        "muscle_paths": muscle_paths,
        "states": len(arm_err),
        "moment_arm_rms_error_mm": float(1e3 * np.sqrt(np.mean(np.square(arm_err)))),
        "moment_arm_largest_rms_error_mm": {
            f"{MUSCLES[i]}/{joints[j]}": float(1e3 * rms(arm_err)[i, j]) for i, j in zip(*worst, strict=True)
        },
        "muscle_torque_rms_nm": dict(zip(joints, map(float, rms(torque_ref)), strict=True)),
        "generalised_force_rms_error_nm": {
            k: dict(zip(joints, map(float, rms(np.array(v))), strict=True)) for k, v in terms.items()
        },
        "open_loop_deg_by_moment_arms": {
            arms_used: {k: float(np.degrees(np.sqrt(np.mean(np.square(v))))) for k, v in rows.items() if v}
            for arms_used, rows in drift.items()
        },
    }


OBS_GROUPS = {"pelvis": range(242, 251)}
for _k, _side in enumerate("rl"):
    _base = 251 + 44 * _k
    OBS_GROUPS.update({f"grf_{_side}": range(_base, _base + 3), f"joints_{_side}": range(_base + 3, _base + 7),
                       f"joint_rates_{_side}": range(_base + 7, _base + 11),
                       f"muscle_force_{_side}": range(_base + 11, _base + 44, 3),
                       f"fibre_length_{_side}": range(_base + 12, _base + 44, 3),
                       f"fibre_velocity_{_side}": range(_base + 13, _base + 44, 3)})  # fmt: skip


def compare_observations(episode: dict, policy, stride: int, muscle_paths: str) -> dict:
    """The 339-d observation this env computes in each ``stride``-th OpenSim state (fibres set to
    OpenSim's tendon lengths, as ``OurPhysics``) against the one OpenSim's L2M2019Env gave there:
    RMS difference and RMS of OpenSim's values, per group of the body part (``OBS_GROUPS``)."""
    import dataclasses

    import jax
    import jax.numpy as jnp
    from mujoco import mjx

    from envs import target_field
    from envs.l2m2019 import L2M2019Env
    from envs.muscles import MuscleState
    from envs.physics import LegState

    env = L2M2019Env(dataclasses.replace(policy.config.env, muscle_paths=muscle_paths))
    m = env.mj_model
    joints = joint_names(m)
    heights = np.asarray(env.physics.params.muscle.parallelogram_height)

    @jax.jit
    def observe(qpos, qvel, activation, fiber):
        d = env.physics.forward(mjx.make_data(env.mjx_model).replace(qpos=qpos, qvel=qvel))
        leg = LegState(d, MuscleState(activation, fiber))
        forces = env.physics.observe(leg)
        field = target_field.init_field(jax.random.PRNGKey(0), env.config.difficulty, params=env._field)
        return env._observation(leg, env._foot_force(forces), forces, field, {}), d.ten_length

    ours, theirs = [], []
    for t in range(0, len(episode["actions"]), stride):
        probe = episode["states"][t]
        qpos = jnp.asarray([probe["q"][j] for j in joints], jnp.float32)
        qvel = jnp.asarray([probe["u"][j] for j in joints], jnp.float32)
        activation = jnp.asarray([probe["activation"][n] for n in MUSCLES], jnp.float32)
        _, mtu = observe(qpos, qvel, activation, jnp.ones(len(MUSCLES), jnp.float32))
        along = np.maximum(np.asarray(mtu) - np.array([probe["tendon_length"][n] for n in MUSCLES]), 1e-4)
        fiber = jnp.asarray(np.sqrt(along**2 + heights**2), jnp.float32)
        ours.append(np.asarray(observe(qpos, qvel, activation, fiber)[0]))
        theirs.append(np.asarray(probe["obs"]))
    ours, theirs = np.array(ours), np.array(theirs)
    rms = lambda x: float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
    return {
        "muscle_paths": muscle_paths,
        "states": len(ours),
        "groups": {
            g: {"rms_difference": rms(ours[:, list(i)] - theirs[:, list(i)]), "rms_opensim": rms(theirs[:, list(i)])}
            for g, i in OBS_GROUPS.items()
        },
        "target_map_max_difference": float(np.abs(ours[:, :242] - theirs[:, :242]).max()),
    }


def print_table(result: dict) -> None:
    print(
        f"\nphysics step {result['sim_dt'] * 1e3:g} ms, muscle paths {result['muscle_paths']}, "
        f"{result['states']} OpenSim states"
    )
    worst = sorted(result["mtu_length_rms_error_mm"].items(), key=lambda kv: -kv[1])[:4]
    print("  muscle-tendon lengths, RMS error: " + ", ".join(f"{m} {e:.2f} mm" for m, e in worst))
    tendon = result["tendon_force_rel_error"]
    print(f"  tendon forces (fibre set to OpenSim's tendon length): RMS error {tendon:.3%} of their RMS")
    worst = sorted(result["tendon_force_rms_error_n"].items(), key=lambda kv: -kv[1])[:4]
    print("    largest: " + ", ".join(f"{m} {e:.1f} N (of {result['tendon_force_rms_n'][m]:.0f})" for m, e in worst))
    fe, fr = result["foot_force_rms_error_n"], result["foot_force_rms_n"]
    print("  foot contact force, RMS error (of RMS): " + ", ".join(f"{a} {fe[a]:.1f} N ({fr[a]:.0f})" for a in "xyz")
          + f"; vertical, loaded feet: {result['foot_vertical_rel_error_loaded']:.2%}")  # fmt: skip
    print(f"  accelerations: RMS error {result['qacc_rel_error']:.2%} of their RMS; by coordinate (rad/s^2):")
    print("    " + ", ".join(f"{c} {e:.1f}/{result['qacc_rms'][c]:.0f}" for c, e in result["qacc_rms_error"].items()))
    theirs = result["qacc_rel_error_opensim_contact"]
    print(f"  accelerations with OpenSim's contact forces put in: RMS error {theirs:.2%}:")
    print("    " + ", ".join(f"{c} {e:.1f}" for c, e in result["qacc_rms_error_opensim_contact"].items()))
    print("  open loop, OpenSim's excitations from its state: joint-angle RMSE after k steps (deg)")
    print("    k    ours   holding the speeds   worst coordinate")
    for k, row in result["open_loop_deg"].items():
        c, e = max(row["by_coordinate"].items(), key=lambda kv: kv[1])
        print(f"    {k:<4} {row['rms']:6.3f} {row['frozen_speed_rms']:10.3f}           {c} {e:.3f}")


def print_forces(torques: dict) -> None:
    print(
        f"\nmuscle paths {torques['muscle_paths']}: moment arms along OpenSim's walking ({torques['states']} states): "
        f"RMS error {torques['moment_arm_rms_error_mm']:.2f} mm; largest: "
        + ", ".join(f"{k} {v:.1f} mm" for k, v in torques["moment_arm_largest_rms_error_mm"].items())
    )
    joints = list(torques["muscle_torque_rms_nm"])
    print("  generalised forces, this project's - OpenSim's, RMS (N m); muscles' own RMS in the first row")
    print("    " + " " * 16 + "".join(f"{c[:14]:>15}" for c in joints))
    print("    " + f"{'muscles (RMS)':<16}" + "".join(f"{torques['muscle_torque_rms_nm'][c]:15.1f}" for c in joints))
    for term, row in torques["generalised_force_rms_error_nm"].items():
        print("    " + f"{term:<16}" + "".join(f"{row[c]:15.2f}" for c in joints))
    for arms_used, row in torques["open_loop_deg_by_moment_arms"].items():
        print(
            f"  open loop (1 ms) with {arms_used} moment arms: joint-angle RMSE after k steps (deg): "
            + ", ".join(f"k={k} {e:.3f}" for k, e in row.items()),
            flush=True,
        )


def write_record(path: Path, record: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, record)
    print(f"wrote {path}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run", default="benchmarks/results/walk3d", help="a run directory (its whole controller)")
    parser.add_argument("--checkpoint", default=None)
    parser.add_argument("--episode", type=int, default=0, help="atsd3 opensim's episode k (its perturbed start)")
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("--stride", type=int, default=5, help="compare at every n-th OpenSim state")
    parser.add_argument("--horizons", type=int, nargs="+", default=[1, 5, 10, 25, 50])
    parser.add_argument(
        "--sim-dt", type=float, nargs="*", default=[0.001, 0.00025], help="physics steps (s) to compare"
    )
    parser.add_argument(
        "--explicit-friction",
        type=float,
        nargs="*",
        default=[],
        help="physics steps (s) to compare with Simbody's friction law explicit (no implicit factor)",
    )
    parser.add_argument(
        "--muscle-paths",
        nargs="*",
        default=None,
        choices=list(MUSCLE_PATHS),
        help="this project's muscle-path fits to compare (default: the run's env.muscle_paths)",
    )
    parser.add_argument("--knee-fit", type=float, nargs=2, default=None, metavar=("LO", "HI"),
                        help="this sim's knee hinge anchored at the centre fitted over LO..HI deg alone")  # fmt: skip
    parser.add_argument(
        "--no-generalised-forces",
        dest="generalised_forces",
        action="store_false",
        help="skip the moment arms, the equations of motion's terms and the corrected open loop",
    )
    parser.add_argument(
        "--opensim-accuracy",
        type=float,
        nargs="*",
        default=[5e-5, 1e-7],
        help="OpenSim integrator accuracies to restart from each state (OpenSim against itself)",
    )
    parser.add_argument("--opensim-stride", type=int, default=20, help="compare OpenSim with itself every n-th state")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()

    from atsd3_jax.training.run import load_policy

    global KNEE_FIT
    KNEE_FIT = tuple(args.knee_fit) if args.knee_fit else None
    policy = load_policy(args.run, checkpoint=args.checkpoint)
    episode = opensim_episode(policy, args.episode, args.seconds, lambda s: print(s, flush=True))
    results, torques, observations = [], [], []
    for muscle_paths in args.muscle_paths or [policy.config.env.muscle_paths]:
        for sim_dt in args.sim_dt:
            results.append(compare(episode, sim_dt, args.stride, args.horizons, muscle_paths=muscle_paths))
            print_table(results[-1])
        for sim_dt in args.explicit_friction:
            results.append(compare(episode, sim_dt, args.stride, args.horizons, True, muscle_paths))
            print("(explicit friction)", end="")
            print_table(results[-1])
        obs = compare_observations(episode, policy, args.stride, muscle_paths)
        observations.append(obs)
        print(
            f"\nmuscle paths {muscle_paths}: the observation here against OpenSim's ({obs['states']} states; "
            f"the target map's largest difference {obs['target_map_max_difference']:.3g}): RMS difference / RMS"
        )
        print(
            "    "
            + ", ".join(f"{g} {r['rms_difference']:.3g}/{r['rms_opensim']:.3g}" for g, r in obs["groups"].items())
        )
        if args.generalised_forces:
            torques.append(
                compare_generalised_forces(episode, args.opensim_stride, policy, args.horizons, muscle_paths)
            )
            print_forces(torques[-1])
    itself = []
    for accuracy in args.opensim_accuracy:
        itself.append(compare_opensim(episode, accuracy, args.opensim_stride, args.horizons, policy))
        row = itself[-1]
        print(f"\nOpenSim restarted at accuracy {accuracy:g} in {row['states']} of its states ({row['wall_s']:.0f} s): "
              "joint-angle RMSE after k steps (deg): "
              + ", ".join(f"k={k} {e:.3f}" for k, e in row["open_loop_deg"].items()), flush=True)  # fmt: skip
    if args.json:
        record = {"command": " ".join(["python benchmarks/sim_step_agreement.py", *sys.argv[1:]]),
                  "date": time.strftime("%Y-%m-%d"), "knee_fit_deg": args.knee_fit, "run": args.run,
                  "checkpoint": args.checkpoint,
                  "episode": args.episode, "seconds": args.seconds, "opensim_steps": len(episode["actions"]),
                  "opensim_fell_s": episode["fell_s"], "stride": args.stride, "results": results,
                  "generalised_forces": torques, "observations": observations, "opensim_restarted": itself}  # fmt: skip
        write_record(args.json, record)
    return 0


if __name__ == "__main__":
    sys.exit(main())

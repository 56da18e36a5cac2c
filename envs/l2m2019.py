"""osim-rl's L2M2019Env ("Learning to Move - Walk Around") on the MJX leg, as a batched JAX env.

Observation (339): the 2 x 11 x 11 target-velocity map in the body frame, then 97 body values
exactly as L2M2019Env lays them out (pelvis height, pitch, roll, 3 velocities in the heading
frame, 3 coordinate rates; per leg right then left: GRF / body weight in the heading frame, 4
joint angles and 4 rates with L2M2019's signs, 11 muscles x (fiber force / Fmax, fiber length /
lopt, fiber velocity / lopt)). Action (22): excitations in [0, 1], right leg then left, each
HAB, HAD, HFL, GLU, HAM, RF, VAS, BFSH, GAS, SOL, TA, held for the 0.01 s control step.

Reward J = R_b + R_g. R_b (L2M2019's): 0.1 alive per step; at each new footstep 10 dT - w_vel |sum (v_pelvis -
v_tgt) dt| - sum a^2 dt; +500 per reached target at difficulty 3; L2M2019's bonus at the time
limit. As in L2M2019, footstep and target events reach the reward one step late. R_g: the
paper's gait reward against the Schwartz 2008 curves (``envs.gait_reward``), its out-of-band
penalty G bounded by ``gait_G_max`` < the alive bonus, so alive + R_g > 0 on every step. Optional
penalties (weights 0 by default): the metabolic proxy, exo torque and power, and the step-length
symmetry index at each heel strike (``step_asymmetry``). Every term is logged in ``metrics`` as
``reward/<term>``. Termination: pelvis below 0.6 m; truncation at the step
limit (1000 steps at difficulty 0-2, 2500 at 3), reported in ``info["truncation"]``.

Models (``model``): "3d", L2M2019's leg, or "planar", osim-rl's "2D" leg with pelvis_list,
pelvis_rotation, pelvis_tz and hip_adduction_r/l locked at 0. Both give the same observation and
actions: every coordinate is read through ``envs.leg_model.coordinate_index`` (a locked one reads
0 angle and 0 rate).

Reset: L2M2019's default pose at rest (pelvis at ``reset_pelvis_height``, every angle 0); or
``init_pose``, osim-rl 3.0.11's ``L2M2019Env.reset(init_pose=...)`` (``init_pose_coordinates``);
or ``reset_from_gait``: the Schwartz 2008 mean pose and joint rates at a random phase, moving
forward at the speed group's walking speed. ``init_qpos_noise`` adds to the joint angles of each.
Muscles start in static equilibrium at ``init_activation`` (fiber velocities 0).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from envs import exoskeleton, gait_reward, impairment, target_field
from envs.contact import CONTACT_SPHERES
from envs.l2m2019_config import (
    ASSISTED,
    INIT_POSE_SIZE,
    L2M2019Config,
    apply_overrides,
    default_config,
    validate_config,
)
from envs.leg_model import COORDINATES, coordinate_index, coordinates_to_qpos, joint_coordinates, load_mj_model
from envs.mjx_env import MjxEnv, State
from envs.patient_config import EXO_JOINTS, MUSCLE_LABELS, SIDES
from envs.physics import LegPhysics, LegState, StepInfo

# osim-rl's per-leg action / observation order and the MJCF muscle of each.
L2M_MUSCLE_ORDER = (
    "abd", "add", "iliopsoas", "glut_max", "hamstrings", "rect_fem", "vasti", "bifemsh",
    "gastroc", "soleus", "tib_ant",
)  # fmt: skip
L2M_MUSCLE_LABELS = MUSCLE_LABELS
N_MUSCLES = 2 * len(MUSCLE_LABELS)
MAP_SIZE = 2 * 11 * 11
BODY_OBS_SIZE = 97
PELVIS_OBS_SIZE = 9  # then per leg: 3 GRF, 4 angles, 4 rates, 11 x 3 muscle values
LEG_OBS_SIZE = (BODY_OBS_SIZE - PELVIS_OBS_SIZE) // 2
# L2M2019Env.observation_space bounds (applied by get_observation_clipped), body part.
_DEG = np.pi / 180


def _body_obs_bounds() -> tuple[np.ndarray, np.ndarray]:
    pelvis_lo = [0.0, -np.pi, -np.pi, -20, -20, -20, -10 * np.pi, -10 * np.pi, -10 * np.pi]
    pelvis_hi = [3.0, np.pi, np.pi, 20, 20, 20, 10 * np.pi, 10 * np.pi, 10 * np.pi]
    leg_lo = [-5, -5, -10, -45 * _DEG, -180 * _DEG, -180 * _DEG, -45 * _DEG] + [-5 * np.pi] * 4 + [0, 0, -50] * 11
    leg_hi = [5, 5, 10, 90 * _DEG, 45 * _DEG, 15 * _DEG, 90 * _DEG] + [5 * np.pi] * 4 + [3, 3, 50] * 11
    lo = np.array([-10.0] * MAP_SIZE + pelvis_lo + leg_lo * 2)
    hi = np.array([10.0] * MAP_SIZE + pelvis_hi + leg_hi * 2)
    return lo, hi


class L2M2019Env(MjxEnv):
    """The L2M2019 walking env on the 22-muscle MJX leg."""

    action_low = 0.0  # excitations
    action_high = 1.0

    def __init__(self, config: L2M2019Config | None = None, config_overrides: dict[str, Any] | None = None):
        self.config = apply_overrides(config or default_config(), config_overrides)
        validate_config(self.config)
        self._mj_model = load_mj_model(model=self.config.model, muscle_paths=self.config.muscle_paths)
        self._mj_model.opt.timestep = self.config.sim_dt
        self.human_mass = float(self._mj_model.body_mass.sum())  # kg, without the exoskeleton
        if self.config.exo.enabled:
            exoskeleton.add_masses(self._mj_model, self.config.exo)
        self.physics = LegPhysics(self._mj_model, impl=self.config.impl)
        m = self._mj_model
        self.n_substeps = round(self.config.ctrl_dt / self.physics.sim_dt)
        if abs(self.n_substeps * self.physics.sim_dt - self.config.ctrl_dt) > 1e-9:
            raise ValueError(
                f"ctrl_dt {self.config.ctrl_dt} is not a multiple of the physics step {self.physics.sim_dt}"
            )
        names = [m.actuator(i).name for i in range(m.nu)]
        order = [f"{mus}_{side}" for side in "rl" for mus in L2M_MUSCLE_ORDER]
        self._action_to_muscle = np.array([order.index(n) for n in names])  # excitation = action[this]
        self._muscle_to_obs = np.array([names.index(n) for n in order])  # obs muscle k = muscle[this]
        self.impairment = impairment.Impairment.from_config(self.config.patient)
        # the excitations kept for the delays: the patient's and the randomised one's
        self._history_length = self.impairment.history_length + self.config.random_excitation_delay
        healthy = self.physics.params.muscle
        patient = impairment.muscle_params(healthy, self.impairment, self._action_to_muscle)
        self.physics.params = self.physics.params._replace(muscle=patient)
        self._volume = impairment.muscle_volumes(patient, healthy.max_isometric_force)  # actuator order
        self.exo = exoskeleton.ExoActuators.from_config(self.config.exo, m) if self.config.exo.enabled else None
        strength = self.impairment.strength[self._action_to_muscle]
        self._lost_strength = (1.0 - strength) / strength  # actuator order
        exo = self.config.exo
        self._assist_weight = exo.strength_assist_gain * self._lost_strength + exo.moment_assist_gain
        self._exo_leg = np.array([SIDES.index(s) for s, _ in self.config.exo.actuators], np.int32)
        self._exo_joint = np.array([EXO_JOINTS.index(j) for _, j in self.config.exo.actuators], np.int32)
        self._field = target_field.field_params(self.config)
        self._qadr = {m.joint(i).name: int(m.jnt_qposadr[i]) for i in range(m.njnt)}
        self._dadr = {m.joint(i).name: int(m.jnt_dofadr[i]) for i in range(m.njnt)}
        self._coord_index = coordinate_index(m)  # model vector (padded) -> 14 coordinates
        self._joint_coord = joint_coordinates(m)  # 14 coordinates -> model vector
        self._ci = {name: i for i, name in enumerate(COORDINATES)}
        if self.config.init_pose:
            pose, rates = init_pose_coordinates(self.config.init_pose)
        else:
            pose, rates = np.zeros(len(COORDINATES)), np.zeros(len(COORDINATES))
            pose[self._ci["pelvis_ty"]] = self.config.reset_pelvis_height
        self._qpos0, self._qvel0 = pose[self._joint_coord], rates[self._joint_coord]
        self.body_weight = float(m.body_mass.sum() * -m.opt.gravity[2])
        self._fmax = self.physics.params.muscle.max_isometric_force
        self._lopt = self.physics.params.muscle.optimal_fiber_length
        self._foot_of_sphere = np.asarray(self.physics.params.contact.foot)
        self._obs_lo, self._obs_hi = _body_obs_bounds()
        translations = ("pelvis_tx", "pelvis_ty", "pelvis_tz")
        self._angle_dofs = np.array([adr for name, adr in self._qadr.items() if name not in translations])
        self._normative = gait_reward.load_normative(self.config.gait_speed)
        self._normative_slope = gait_reward.mean_slope(self._normative)
        self._gait_speed = gait_reward.walking_speed(self.config.gait_speed, leg_length(m), -m.opt.gravity[2])
        self._joint_weights = np.array([self.config.w_hip_flexion, self.config.w_hip_adduction,
                                        self.config.w_knee, self.config.w_ankle])  # fmt: skip
        self._contact_sites = np.asarray(self.physics.params.contact.site_id)
        self._contact_radius = np.asarray(self.physics.params.contact.radius)
        self._heel_bodies = np.array([m.body(f"calcn_{side}").id for side in "rl"])
        # traced once per env and reused inside every program that calls them (tracing the leg's step
        # costs seconds; XLA inlines the call, so it compiles as before)
        self._jitted_reset = jax.jit(self._reset)
        self._jitted_step = jax.jit(self._step)

    # -- MjxEnv interface -------------------------------------------------------------------
    @property
    def action_size(self) -> int:
        """22 excitations, then one command per exo torque (``ExoConfig.actuators``) if any."""
        return self._mj_model.nu + self.exo_size

    @property
    def exo_size(self) -> int:
        return self.exo.size if self.exo is not None else 0

    @property
    def mj_model(self) -> mujoco.MjModel:
        return self._mj_model

    @property
    def mjx_model(self) -> mjx.Model:
        return self.physics.mjx_model

    @property
    def observation_size(self) -> int:
        return MAP_SIZE + BODY_OBS_SIZE + self.exo_size

    @property
    def action_actuators(self) -> np.ndarray:
        """[22] the MJCF actuator of each action / observation muscle (right then left, L2M order)."""
        return self._muscle_to_obs

    def reset(self, rng: jax.Array) -> State:
        """A fresh episode from ``rng`` (one env; vmap it for a batch). Jitted once per env, so every
        program that resets this env (the initial state, the auto-reset inside a training step, an
        evaluation) reuses one trace of it."""
        return self._jitted_reset(rng)

    def step(self, state: State, action: jax.Array) -> State:
        """One control step (one env): ``action`` held for ``n_substeps`` physics steps; jitted once per
        env as ``reset``."""
        self._check_action(action)
        return self._jitted_step(state, action)

    def _check_action(self, action: jax.Array) -> None:
        if action.shape[-1] not in (N_MUSCLES, self.action_size):
            raise ValueError(
                f"action has {action.shape[-1]} values; the env takes {self.action_size}"
                + (f" (or {N_MUSCLES}: the exoskeleton unpowered)" if self.exo is not None else "")
            )

    def _reset(self, rng: jax.Array) -> State:
        c = self.config
        k_noise, k_field, k_next = jax.random.split(rng, 3)
        qpos = jnp.asarray(self._qpos0, dtype=jnp.float32)
        qvel = jnp.asarray(self._qvel0, dtype=jnp.float32)
        if c.init_qpos_noise > 0:
            noise = c.init_qpos_noise * jax.random.normal(k_noise, (len(self._angle_dofs),))
            qpos = qpos.at[self._angle_dofs].add(noise)
        phase = gait_reward.init_phase(c.gait_default_stride)
        if c.reset_from_gait:
            k_noise, k_phase = jax.random.split(k_noise)
            qpos, qvel, phase = self.gait_state(qpos, jax.random.uniform(k_phase, (), maxval=100.0))
        # Static muscle equilibrium, as OpenSim's equilibrateMuscles: with init_pose only the pelvis
        # translates, so every muscle-tendon lengthening speed is 0 and the static equilibrium is the
        # one Thelen's model gives; with reset_from_gait the fibers start at velocity 0.
        leg = self.physics.init(qpos, qvel, activation=c.init_activation)
        forces = self.physics.observe(leg)
        field = target_field.init_field(k_field, c.difficulty, params=self._field)
        info = {
            "rng": k_next,
            "muscle": leg.muscle,
            "field": field,
            "step": jnp.zeros((), jnp.int32),
            "truncation": jnp.zeros(()),
            "contact": jnp.ones(2, bool),  # L2M2019 starts with both feet counted in contact
            "footstep_new": jnp.zeros((), bool),
            "footsteps": jnp.zeros((), jnp.int32),
            "since_footstep": jnp.zeros(2),  # time and effort (sum a^2 dt) since the last footstep
            "velocity_error": jnp.zeros(2),  # sum (v_pelvis - v_tgt) dt since the last footstep
            "target_reached": jnp.zeros((), bool),
            "phase": phase,
        }
        if self._history_length:
            info["excitation_history"] = jnp.full((self._history_length, N_MUSCLES), c.init_activation)
        info.update(self._random_muscle_timing(rng))
        if self.exo is not None:
            info["exo_torque"] = jnp.zeros(self.exo.size)
            info["exo_assist"] = self._exo_assist(leg, forces)
        if c.w_step_symmetry > 0:
            info["step_length"] = jnp.zeros(2)  # each leg's last step length (m; 0: none yet)
        if c.assisted:
            info["assist_scale"] = jnp.ones(())  # the training wheels' gains x this (a curriculum lowers it)
        obs = self._observation(leg, self._foot_force(forces), forces, field, info)
        zero = jnp.zeros(())
        metrics = {f"reward/{k}": zero for k in self.reward_terms}
        height = leg.data.qpos[self._qadr["pelvis_ty"]]
        metrics.update({"footsteps": zero, "targets_reached": zero, "pelvis_height": height,
                        "gait_phase_r": zero, "gait_phase_l": zero,
                        "metabolic": self._metabolic(leg.muscle.activation), "gait_deviation": zero})  # fmt: skip
        if self.exo is not None:
            torque = info["exo_torque"]
            metrics.update(self._exo_metrics(torque, exoskeleton.power(self.exo, torque, leg.data.qvel)))
        return State(leg.data, obs, zero, zero, metrics, info)

    reward_terms = ("alive", "footstep", "velocity", "effort", "target", "time_limit", "gait_F", "gait_G",
                    "metabolic", "exo_torque", "exo_power", "step_symmetry")  # fmt: skip

    def _metabolic(self, activation: jax.Array) -> jax.Array:
        """The metabolic cost proxy (``L2M2019Config.w_metabolic``) of activations in actuator order."""
        return jnp.sum(self._volume * activation**2)

    def _exo_metrics(self, torque: jax.Array, power: jax.Array) -> dict[str, jax.Array]:
        out = {f"exo/torque_{n}": torque[k] for k, n in enumerate(self.exo.names)}
        out.update({f"exo/power_{n}": power[k] for k, n in enumerate(self.exo.names)})
        return out

    def _exo_assist(self, leg: LegState, forces: StepInfo) -> jax.Array:
        """[n] the base torques (N m) at a state: strength-restoring and muscle-proportional
        (``ExoConfig.strength_assist_gain``, ``ExoConfig.moment_assist_gain``)."""
        if not np.any(self._assist_weight):
            return jnp.zeros(self.exo.size)
        moment = leg.data._impl.actuator_moment
        return exoskeleton.assist_torque(self.exo, moment, forces.fiber.tendon_force, self._assist_weight)

    def _assist(self, d, scale=1.0) -> jax.Array:
        """[nv] the training wheels' torques on the pelvis, their gains x ``scale`` (the state's
        ``info["assist_scale"]``, 1 at reset)."""
        c, out = self.config, jnp.zeros(self.mjx_model.nv, d.qvel.dtype)
        stiffness, damping = c.assist_stiffness or (0.0,) * 3, c.assist_damping or (0.0,) * 3
        for name, k, b in zip(ASSISTED, stiffness, damping, strict=True):
            if (k or b) and name in self._dadr:
                dof = self._dadr[name]
                out = out.at[dof].set(-k * d.qpos[self._qadr[name]] - b * d.qvel[dof])
        return scale * out

    def _random_muscle_timing(self, rng: jax.Array) -> dict[str, jax.Array]:
        """An episode's draws of ``random_activation_time_scale`` and ``random_excitation_delay``
        (info entries; none when both are off), from a key of their own: the reset's other draws
        stay as they are without them."""
        c, out = self.config, {}
        k_scale, k_delay = jax.random.split(jax.random.fold_in(rng, 0x7133))
        if c.random_activation_time_scale:
            lo, hi = c.random_activation_time_scale
            out["activation_time_scale"] = jax.random.uniform(k_scale, (), minval=lo, maxval=hi)
        if c.random_excitation_delay:
            out["excitation_delay"] = jax.random.randint(k_delay, (), 0, c.random_excitation_delay + 1)
        return out

    def _muscle_params(self, info: dict):
        """The force laws' parameters of an episode: ``self.physics.params`` with its time constants
        x the episode's ``activation_time_scale`` (None: the env's own, no randomisation)."""
        if "activation_time_scale" not in info:
            return None
        p, scale = self.physics.params, info["activation_time_scale"]
        muscle = p.muscle._replace(activation_time_constant=p.muscle.activation_time_constant * scale,
                                   deactivation_time_constant=p.muscle.deactivation_time_constant * scale)  # fmt: skip
        return p._replace(muscle=muscle)

    def _excitation(self, state: State, action: jax.Array) -> tuple[jax.Array, dict]:
        """The muscles' excitations (actuator order) for ``action``'s commands: delayed and with
        the spastic reflex of the patient (and the episode's random delay); and the info entries
        this moves."""
        u, info = action[:N_MUSCLES], {}
        if self._history_length:
            delay = self.impairment.delay
            if "excitation_delay" in state.info:
                delay = delay + state.info["excitation_delay"]
            u, info["excitation_history"] = impairment.delayed_excitation(state.info["excitation_history"], u, delay)
        if self.impairment.spastic:
            legs = state.obs[MAP_SIZE + PELVIS_OBS_SIZE : MAP_SIZE + BODY_OBS_SIZE].reshape(2, LEG_OBS_SIZE)
            velocity = legs[:, 11:].reshape(2, len(MUSCLE_LABELS), 3)[..., 2].reshape(-1)  # lopt/s, action order
            u = impairment.spastic_excitation(u, velocity, self.impairment)
        return u[self._action_to_muscle], info

    def _step(self, state: State, action: jax.Array) -> State:
        c = self.config
        info = state.info
        action = jnp.clip(action, 0.0, 1.0)
        excitation, moved = self._excitation(state, action)
        qfrc = None
        if self.exo is not None:
            command = 2.0 * action[N_MUSCLES:] - 1.0 if action.shape[-1] > N_MUSCLES else jnp.zeros(self.exo.size)
            moved["exo_torque"] = exoskeleton.next_torque(
                self.exo, info["exo_torque"], command, c.ctrl_dt, info["exo_assist"]
            )
            qfrc = exoskeleton.generalized_force(self.exo, moved["exo_torque"], self.mjx_model.nv)
        if c.assisted:
            assist = self._assist(state.data, info["assist_scale"])
            qfrc = assist if qfrc is None else qfrc + assist
        leg = LegState(state.data, info["muscle"])
        leg = self.physics.step(leg, excitation, self.n_substeps, qfrc, self._muscle_params(info))
        forces = self.physics.observe(leg)
        if self.exo is not None:
            moved["exo_assist"] = self._exo_assist(leg, forces)
        d = leg.data
        step = info["step"] + 1
        dt = c.ctrl_dt
        # reward, with the footstep / target flags of the previous step (as L2M2019)
        field = info["field"]
        q, v, ci = self.coordinates(d.qpos), self.coordinates(d.qvel), self._ci
        xy = jnp.stack([q[ci["pelvis_tx"]], -q[ci["pelvis_tz"]]])
        v_body = jnp.stack([v[ci["pelvis_tx"]], -v[ci["pelvis_tz"]]])
        v_tgt = target_field.global_velocity(field, xy, c.difficulty, self._field)
        height = q[ci["pelvis_ty"]]
        terminated = height < c.termination_height
        at_limit = step >= c.episode_steps
        terms, since, vel_err = basic_reward(
            c, info, v_body - v_tgt, jnp.sum(leg.muscle.activation**2), terminated, at_limit
        )

        # then footsteps, the gait phase and the target field move on
        foot = self._foot_force(forces)
        contact = foot[:, 1] > c.footstep_threshold_bw * self.body_weight
        new_step = new_footstep(info["contact"], contact)
        strikes = contact & ~info["contact"]  # each foot's touch-down
        phase = gait_reward.update_phase(info["phase"], strikes, dt)
        if c.gait_phase == "contact":
            phase_pct = gait_reward.contact_phase_pct(phase)
        else:
            phase_pct = gait_reward.clock_phase_pct(step * dt, c.gait_clock_period)
        mean, sd = gait_reward.desired(self._normative, phase_pct)
        angles = gait_reward.clinical_angles_deg(q, ci)
        gait_deviation = gait_reward.squared_deviation_sd(angles, mean, sd, self._joint_weights)
        if c.gait_reward:
            _, terms["gait_F"], terms["gait_G"] = gait_reward.gait_reward(
                angles, mean, sd, self._joint_weights, c.w_F, c.w_G, c.gait_G_max
            )
        else:
            terms["gait_F"] = terms["gait_G"] = jnp.zeros(())
        metabolic = self._metabolic(leg.muscle.activation)
        terms["metabolic"] = -c.w_metabolic * metabolic
        terms["step_symmetry"] = jnp.zeros(())
        if c.w_step_symmetry > 0:
            heels = d.xpos[self._heel_bodies, :2]
            asymmetry, moved["step_length"] = step_asymmetry(info["step_length"], strikes, heels)
            terms["step_symmetry"] = -c.w_step_symmetry * asymmetry
        terms["exo_torque"] = terms["exo_power"] = jnp.zeros(())
        exo_metrics = {}
        if self.exo is not None:
            torque = moved["exo_torque"]
            power = exoskeleton.power(self.exo, torque, d.qvel)
            terms["exo_torque"] = -c.w_exo_torque * jnp.mean((torque / self.exo.peak) ** 2)
            terms["exo_power"] = -c.w_exo_power * jnp.sum(jnp.abs(power)) / self.human_mass
            exo_metrics = self._exo_metrics(torque, power)
        reward = sum(terms.values())
        k_field, k_next = jax.random.split(info["rng"])
        field = target_field.update_field(field, k_field, xy, dt, c.difficulty, self._field)
        truncated = at_limit & ~terminated
        new_info = {
            **info,
            **moved,
            "rng": k_next,
            "muscle": leg.muscle,
            "field": field,
            "step": step,
            "truncation": truncated.astype(jnp.float32),
            "contact": contact,
            "footstep_new": new_step,
            "footsteps": info["footsteps"] + new_step.astype(jnp.int32),
            "since_footstep": since,
            "velocity_error": vel_err,
            "target_reached": field.reached,
            "phase": phase,
        }
        obs = self._observation(leg, foot, forces, field, new_info)
        metrics = {f"reward/{k}": jnp.asarray(v, jnp.float32) for k, v in terms.items()}
        metrics.update(
            {
                "footsteps": new_info["footsteps"].astype(jnp.float32),
                "targets_reached": (field.target_index - 1).astype(jnp.float32),
                "pelvis_height": height,
                "gait_phase_r": phase_pct[0],
                "gait_phase_l": phase_pct[1],
                "metabolic": metabolic,
                "gait_deviation": gait_deviation,
                **exo_metrics,
            }
        )
        done = (terminated | at_limit).astype(jnp.float32)
        return State(d, obs, jnp.asarray(reward, jnp.float32), done, metrics, new_info)

    def gait_state(self, qpos: jax.Array, phase_pct: jax.Array):
        """Reset qpos, qvel and phase from the normative curves: right leg at phase_pct (%), left
        half a cycle later. Other coordinates keep their ``qpos`` values.

        Joint angles are the mean curves; their rates are the curves' phase derivatives
        (``gait_reward.mean_slope``) times 100 / ``gait_default_stride``; pelvis_tx moves at the
        speed group's walking speed; every other rate is 0. The pelvis is lowered until the lowest
        contact sphere is 1 cm into the floor. The planar model ignores the hip adduction curve.
        """
        c = self.config
        both = jnp.stack([phase_pct, jnp.mod(phase_pct + 50.0, 100.0)])
        mean, _ = gait_reward.desired(self._normative, both)  # [2 legs, 4 joints], clinical degrees
        slope = gait_reward.interpolate(self._normative_slope, self._normative.pct, both)  # degrees per %
        q = self.coordinates(qpos)
        v = jnp.zeros_like(q).at[self._ci["pelvis_tx"]].set(self._gait_speed)
        for k, side in enumerate("rl"):
            for j, joint in enumerate(gait_reward.JOINTS):
                i = self._ci[f"{gait_reward.COORDINATE_OF[joint]}_{side}"]
                sign = gait_reward.CLINICAL_SIGN[joint]
                q = q.at[i].set(jnp.radians(mean[k, j]) * sign)
                v = v.at[i].set(jnp.radians(slope[k, j]) * (100.0 / c.gait_default_stride) * sign)
        qpos = q[self._joint_coord]
        d = mjx.kinematics(self.mjx_model, mjx.make_data(self.mjx_model).replace(qpos=qpos))
        bottom = jnp.min(d.site_xpos[self._contact_sites, 2] - self._contact_radius)
        qpos = qpos.at[self._qadr["pelvis_ty"]].add(-bottom - 0.01)
        stride = jnp.full(2, c.gait_default_stride, jnp.float32)
        phase = gait_reward.PhaseState(both / 100.0 * stride, stride)
        return qpos, v[self._joint_coord], phase

    def coordinates(self, x: jax.Array) -> jax.Array:
        """[14] ``COORDINATES`` values (from qpos) or rates (from qvel) of the model; locked ones 0."""
        return jnp.concatenate([x, jnp.zeros(1, x.dtype)])[self._coord_index]

    # -- evaluation -------------------------------------------------------------------------
    def gait_record(self, state: State) -> dict[str, jax.Array]:
        """What gait analysis (``atsd3_jax.analysis.gait``) records after a step, for one env.

        angles [2 legs, 4 joints]: clinical degrees in ``gait_reward.JOINTS`` order (flexion,
        adduction, knee flexion, dorsiflexion +); grf [2]: vertical GRF in body weights; contact
        [2]: the env's foot contact (GRF above ``footstep_threshold_bw``); activation [22]:
        muscle activations in the action order (right then left, ``L2M_MUSCLE_LABELS``);
        pelvis_xy, pelvis_velocity, target_velocity [2]: the ground plane of L2M2019's target
        map; heel_xy [2 legs, 2]: calcaneus origins on the ground plane; pelvis_height; fallen
        (pelvis below ``termination_height``); qpos (the model's own, for rendering); metabolic: the
        metabolic cost proxy (``L2M2019Config.w_metabolic``); exo_torque, exo_power [2 legs, 3
        joints]: the exoskeleton's torques (N m, clinical signs) and powers (W) at hip, knee and
        ankle, 0 where it has no actuator.
        """
        d, c, a = state.data, self.config, self._ci
        exo_torque = exo_power = jnp.zeros((2, len(EXO_JOINTS)))
        if self.exo is not None:
            torque = state.info["exo_torque"]
            where = (self._exo_leg, self._exo_joint)
            exo_torque = exo_torque.at[where].set(torque)
            exo_power = exo_power.at[where].set(exoskeleton.power(self.exo, torque, d.qvel))
        q, v = self.coordinates(d.qpos), self.coordinates(d.qvel)
        xy = jnp.stack([q[a["pelvis_tx"]], -q[a["pelvis_tz"]]])
        velocity = jnp.stack([v[a["pelvis_tx"]], -v[a["pelvis_tz"]]])
        grf_z = [state.obs[MAP_SIZE + PELVIS_OBS_SIZE + k * LEG_OBS_SIZE + 2] for k in (0, 1)]
        heels = d.xpos[self._heel_bodies]  # world (x, y_w, z_w); the map's ground plane is (x, y_w)
        return {
            "angles": gait_reward.clinical_angles_deg(q, a),
            "grf": jnp.stack(grf_z),
            "contact": state.info["contact"],
            "activation": state.info["muscle"].activation[self._muscle_to_obs],
            "pelvis_xy": xy,
            "pelvis_velocity": velocity,
            "target_velocity": target_field.global_velocity(state.info["field"], xy, c.difficulty, self._field),
            "heel_xy": heels[:, :2],
            "pelvis_height": q[a["pelvis_ty"]],
            "fallen": q[a["pelvis_ty"]] < c.termination_height,
            "qpos": d.qpos,
            "metabolic": self._metabolic(state.info["muscle"].activation),
            "exo_torque": exo_torque,
            "exo_power": exo_power,
        }

    # -- observation ------------------------------------------------------------------------
    def _foot_force(self, forces: StepInfo) -> jax.Array:
        """[2, 3] force of the ground on each foot (right, left) in OpenSim's ground frame."""
        world = jnp.stack([forces.contact.force[self._foot_of_sphere == k].sum(0) for k in (0, 1)])
        return jnp.stack([world[:, 0], world[:, 2], -world[:, 1]], axis=-1)  # (x, z_w, -y_w)

    def _observation(self, leg: LegState, foot_force, forces: StepInfo, field: target_field.FieldState,
                     info: dict) -> jax.Array:  # fmt: skip
        c = self.config
        q, v = self.coordinates(leg.data.qpos), self.coordinates(leg.data.qvel)
        a = self._ci
        yaw = q[a["pelvis_rotation"]]
        xy = jnp.stack([q[a["pelvis_tx"]], -q[a["pelvis_tz"]]])
        vmap = target_field.local_map(field, xy, yaw, c.difficulty, self._field).reshape(-1)
        cy, sy = jnp.cos(yaw), jnp.sin(yaw)
        vx, vy, vz = v[a["pelvis_tx"]], v[a["pelvis_ty"]], v[a["pelvis_tz"]]
        pelvis = jnp.stack(
            [
                q[a["pelvis_ty"]],
                -q[a["pelvis_tilt"]],
                q[a["pelvis_list"]],
                cy * vx - sy * vz,
                -(sy * vx + cy * vz),
                vy,
                -v[a["pelvis_tilt"]],
                v[a["pelvis_list"]],
                v[a["pelvis_rotation"]],
            ]
        )
        foot = foot_force / self.body_weight
        fiber = forces.fiber
        f = (fiber.fiber_force / self._fmax)[self._muscle_to_obs].reshape(2, 11)
        l = (fiber.fiber_length / self._lopt)[self._muscle_to_obs].reshape(2, 11)
        vel = (fiber.fiber_velocity / self._lopt)[self._muscle_to_obs].reshape(2, 11)
        legs = []
        for k, side in enumerate("rl"):
            gx = cy * foot[k, 0] - sy * foot[k, 2]
            gy = sy * foot[k, 0] + cy * foot[k, 2]
            grf = jnp.stack([gx, gy if side == "r" else -gy, foot[k, 1]])
            joints = jnp.stack(
                [-q[a[f"hip_adduction_{side}"]], -q[a[f"hip_flexion_{side}"]], q[a[f"knee_angle_{side}"]],
                 -q[a[f"ankle_angle_{side}"]]]
            )  # fmt: skip
            rates = jnp.stack(
                [-v[a[f"hip_adduction_{side}"]], -v[a[f"hip_flexion_{side}"]], v[a[f"knee_angle_{side}"]],
                 -v[a[f"ankle_angle_{side}"]]]
            )  # fmt: skip
            muscles = jnp.stack([f[k], l[k], vel[k]], axis=-1).reshape(-1)
            legs.append(jnp.concatenate([grf, joints, rates, muscles]))
        obs = jnp.concatenate([vmap, pelvis, *legs]).astype(jnp.float32)
        if c.clip_observation:
            obs = jnp.clip(obs, self._obs_lo, self._obs_hi)
        if self.exo is not None:
            obs = jnp.concatenate([obs, (info["exo_torque"] / self.exo.peak).astype(jnp.float32)])
        return obs


ASSIST_SCALE = "assist_scale"  # info key: the training wheels' gains x this


def with_assist_scale(state, scale):
    """``state`` (one env's or a batch's) with its training wheels at ``scale`` x their gains;
    unchanged if the env has no wheels (no ``info["assist_scale"]``)."""
    if ASSIST_SCALE not in state.info:
        return state
    return state.replace(info={**state.info, ASSIST_SCALE: jnp.full_like(state.info[ASSIST_SCALE], scale)})


def leg_length(mj_model: mujoco.MjModel) -> float:
    """Hip joint centre height above the soles (lowest contact sphere) in the zero pose, m: the
    leg length that scales Schwartz 2008's dimensionless speeds (``gait_reward.walking_speed``)."""
    d = mujoco.MjData(mj_model)
    d.qpos[:] = coordinates_to_qpos(mj_model, {})
    mujoco.mj_kinematics(mj_model, d)
    spheres = [mj_model.site(name).id for name in CONTACT_SPHERES]
    sole = np.min(d.site_xpos[spheres, 2] - mj_model.site_size[spheres, 0])
    return float(d.xpos[mj_model.body("femur_r").id, 2] - sole)


def init_pose_coordinates(pose: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """[14] ``COORDINATES`` values and rates of osim-rl 3.0.11's ``L2M2019Env.reset(init_pose=pose)``.

    pose: forward speed, rightward speed, pelvis height, trunk lean, then for the right and the left
    leg hip adduct, hip flex, knee extend, ankle flex. pelvis_tx rate = pose[0], pelvis_tz rate =
    pose[1] (OpenSim's z is rightward), pelvis_ty = pose[2], pelvis_tilt = -pose[3], per leg
    hip_adduction = -add, hip_flexion = -flex, knee_angle = +knee, ankle_angle = -ankle; every
    other coordinate and rate 0 (the MJCF's joints are the coordinates, same names and signs).
    """
    p = [float(x) for x in pose]
    if len(p) != INIT_POSE_SIZE:
        raise ValueError(f"init_pose must have {INIT_POSE_SIZE} values, got {len(p)}")
    values = dict.fromkeys(COORDINATES, 0.0)
    values.update(pelvis_ty=p[2], pelvis_tilt=-p[3])
    for k, side in enumerate("rl"):
        add, flex, knee, ankle = p[4 + 4 * k : 8 + 4 * k]
        values.update({f"hip_adduction_{side}": -add, f"hip_flexion_{side}": -flex,
                       f"knee_angle_{side}": knee, f"ankle_angle_{side}": -ankle})  # fmt: skip
    rates = dict.fromkeys(COORDINATES, 0.0)
    rates.update(pelvis_tx=p[0], pelvis_tz=p[1])
    return np.array([values[c] for c in COORDINATES]), np.array([rates[c] for c in COORDINATES])


def new_footstep(previous_contact: jax.Array, contact: jax.Array) -> jax.Array:
    """L2M2019's footstep: a rising edge of contact on either foot."""
    return jnp.any(contact & ~previous_contact)


def step_asymmetry(last_length: jax.Array, strikes: jax.Array, heels: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The step-length symmetry index of this step's heel strikes, and each leg's last step length.

    last_length [2]: each leg's last step length (0: none yet); strikes [2]: which feet touch down
    now; heels [2 legs, 2]: the heels on the ground plane. A strike's step length is the distance
    between the heels; the index, |L - L_other| / mean(L, L_other), counts where the other leg has
    stepped, summed over the striking legs."""
    length = jnp.where(strikes, jnp.linalg.norm(heels[0] - heels[1]), last_length)
    other = length[::-1]
    pair = 0.5 * (length + other)
    index = jnp.abs(length - other) / jnp.maximum(pair, 1e-6)
    return jnp.sum(jnp.where(strikes & (other > 0), index, 0.0)), length


def basic_reward(c: L2M2019Config, info: dict, velocity_error, effort_rate, terminated, at_limit):
    """R_b of one step: L2M2019's reward terms, from the previous step's footstep/target flags.

    velocity_error: v_pelvis - v_tgt at the pelvis (2-D); effort_rate: sum of squared
    activations. Returns (terms, time-and-effort since the last footstep, summed velocity error).
    """
    dt = c.ctrl_dt
    since = info["since_footstep"] + jnp.stack([jnp.asarray(dt), effort_rate * dt])
    vel_err = info["velocity_error"] + velocity_error * dt
    if c.difficulty == 3:
        success = (~terminated) & at_limit & (info["footsteps"] > 5)
    else:
        success = jnp.zeros((), bool)
    settle = info["footstep_new"] | success
    r_footstep = jnp.where(settle, c.footstep_weight * since[0], 0.0)
    r_velocity = jnp.where(settle, -c.velocity_penalty * jnp.linalg.norm(vel_err), 0.0)
    r_effort = jnp.where(settle, -c.effort_weight * since[1], 0.0)
    since = jnp.where(settle, 0.0, since)
    vel_err = jnp.where(settle, 0.0, vel_err)
    r_target = jnp.where(info["target_reached"], c.target_bonus, 0.0) if c.difficulty == 3 else jnp.zeros(())
    r_limit = jnp.zeros(())
    if c.time_limit_bonus and c.difficulty != 3:
        r_limit = jnp.where((~terminated) & at_limit, c.footstep_weight * since[0] + 10.0, 0.0)
    terms = {
        "alive": jnp.asarray(c.alive_reward),
        "footstep": r_footstep,
        "velocity": r_velocity,
        "effort": r_effort,
        "target": r_target,
        "time_limit": r_limit,
    }
    return terms, since, vel_err

"""The L2M2019 env's config (``L2M2019Config``) and its checks, free of JAX and MuJoCo, so the
command line resolves and checks a config, or prints its help, without importing either."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Any

from envs.config_utils import replace_fields
from envs.leg_model import MODELS, MUSCLE_PATHS
from envs.patient_config import MAX_EXCITATION_DELAY, ExoConfig, PatientConfig, validate_exo, validate_patient

INIT_POSE_SIZE = 12  # osim-rl 3.0.11's init_pose
DIFFICULTY_LEVELS = (0, 1, 2, 3)  # envs.target_field.DIFFICULTY's keys
ASSISTED = ("pelvis_tilt", "pelvis_list", "pelvis_rotation")  # the training wheels' coordinates
SPEED_GROUPS = ("very_slow", "slow", "free", "fast", "very_fast")  # Schwartz et al. 2008's walking speeds


@dataclass(frozen=True)
class L2M2019Config:
    """Every constant of the env. Defaults are L2M2019's unless noted."""

    difficulty: int = 2  # 0: constant 1.4 m/s; 1: straight; 2: +/-90 deg (the paper's code); 3: +/-180, 2 targets
    ctrl_dt: float = 0.01  # s per control step (10 physics steps of 1 ms)
    # s per physics step (ctrl_dt must be a multiple); the model file's 1 ms. Smaller steps are
    # closer to OpenSim's variable-step integrator in closed loop (benchmarks/sim_sensitivity.py)
    sim_dt: float = 0.001
    model: str = "3d"  # leg: "3d" (L2M2019's) or "planar" (osim-rl's 2D: pelvis list/rotation/tz, hip adduction locked)
    # the muscle paths' fit where MJCF cannot state OpenSim's (envs/model/fit_paths.py): "full_range" (every
    # record's) or "walking_range" (walking's joint ranges alone: nearer OpenSim's moment arms in walking,
    # benchmarks/sim_step_agreement.py)
    muscle_paths: str = "full_range"
    reset_pelvis_height: float = 0.94  # m; every joint angle 0 (unused with init_pose)
    # osim-rl's reset(init_pose=...): 12 values (fwd speed, right speed, pelvis height, trunk lean, then right
    # and left leg: hip adduct, hip flex, knee extend, ankle flex); () = the default pose above. The planar
    # model ignores the right speed and hip adductions (locked coordinates, as OpenSim holds them)
    init_pose: tuple = ()
    time_limit: int = 0  # steps; 0 = L2M2019's (1000 at difficulty 0-2, 2500 at 3)
    termination_height: float = 0.6  # m, pelvis origin
    init_activation: float = 0.05  # every muscle's activation at reset
    init_qpos_noise: float = 0.0  # std of a Gaussian added to the reset joint angles (rad); 0 = deterministic
    clip_observation: bool = False  # L2M2019's get_observation_clipped bounds
    footstep_threshold_bw: float = 0.05  # vertical GRF above this (in body weights) counts as contact
    # target velocity field (envs.target_field.FieldParams)
    sink_distance_min: float = 5.0  # m: the next sink lies this far away (min..max)
    sink_distance_max: float = 7.0  # m
    target_speed_min: float = 0.8  # m/s: target speed range away from a sink
    target_speed_max: float = 1.8  # m/s
    slow_down_radius: float = 1.0  # m: the target speed falls to 0 within this of a sink
    reach_radius: float = 0.3  # m: a sink counts as reached within this
    reach_time_min: float = 2.0  # s: ... after staying this long (U(min, max))
    reach_time_max: float = 4.0  # s
    constant_target_speed: float = 1.4  # difficulty 0
    alive_reward: float = 0.1  # per step alive
    footstep_weight: float = 10.0  # L2M2019's footstep reward scale
    effort_weight: float = 1.0  # weight of the summed squared activations in the footstep reward
    velocity_weight: float = -1.0  # < 0: L2M2019's (1 at difficulty 0-2, 3 at 3); 0 turns it off
    target_bonus: float = 500.0  # per reached target, difficulty 3 only
    time_limit_bonus: bool = True  # L2M2019's reward at the step limit (see module docstring)
    # R_g, the paper's gait reward (envs.gait_reward). Joint weights 0.125 on 4 joints x 2 legs (1 in
    # all). The F part is at most 0.079-0.091 per step (every angle on its curve; normative SDs 2.8-9.5
    # deg). The paper's linear G part costs w_G x 0.125 = 0.000625 per degree outside the band per
    # joint: 0.05 at 10 deg on all 8 joints, 0.1 (the alive reward) at 20. Measured (default config,
    # until the fall at step 85-112), per step: standing at 0.05 excitation F 0.026, linear G -0.083
    # (-0.034..-0.153); random excitations F 0.018, G -0.126 (to -0.20). alive + R_g went below 0
    # (standing from step 71; random play returned -1.0..+0.3), so surviving longer cost reward.
    # gait_G_max bounds the G part: -gait_G_max tanh(-w_G G / gait_G_max) (gait_reward.bounded_penalty;
    # the paper's linear G to within 3 % up to 0.3 gait_G_max, strictly monotone), so every alive step
    # earns alive_reward + R_g > 0.1 - 0.05. Then: G -0.043 standing, -0.049 random (return 6.0-7.4).
    gait_reward: bool = True
    gait_speed: str = "free"  # Schwartz 2008 speed group: very_slow, slow, free, fast, very_fast
    gait_phase: str = "contact"  # "contact": from each leg's heel strikes; "clock": open loop
    gait_clock_period: float = 1.5  # s, for gait_phase = "clock" (the paper's code: 1.5 s)
    gait_default_stride: float = 1.1  # s, phase rate before a leg's first full stride
    w_hip_flexion: float = 0.125  # gait reward weight of the hip flexion angle (per leg)
    w_hip_adduction: float = 0.125  # 0 reproduces the paper's Eq. 13 (three joints)
    w_knee: float = 0.125  # ... of the knee angle
    w_ankle: float = 0.125  # ... of the ankle angle
    w_F: float = 1.0  # weight of the in-band part F of R_g
    w_G: float = 0.005  # weight of the out-of-band penalty G of R_g (per degree)
    gait_G_max: float = 0.05  # bound of the G part per step (both legs, all joints), 0 < it < alive_reward
    # start each episode in the normative pose and joint rates at a random phase (left leg half a cycle
    # on, stride time gait_default_stride), pelvis moving forward at the gait_speed group's walking speed
    reset_from_gait: bool = False
    # the leg's impairments (envs.impairment): a preset's name (healthy, weak_plantarflexors,
    # hemiparetic_right, slow_activation_elderly; envs.patient_config) or its fields
    patient: PatientConfig = field(default_factory=PatientConfig)
    # a powered exoskeleton (envs.exoskeleton): a preset's name (none, hip, knee, ankle, ankle_right,
    # hip_knee_ankle) or its fields. With one, the action is the 22 excitations then one command in
    # [0, 1] per exo torque (0.5: no torque; torque = peak (2 a - 1)), and the observation ends with
    # each exo torque / its peak; 22 excitations alone leave the exoskeleton unpowered
    exo: ExoConfig = field(default_factory=ExoConfig)
    # metabolic cost proxy per step: sum over muscles of volume x activation^2 / the healthy leg's
    # total volume (volume ~ Fmax x lopt, the specific tension cancels): 1 with every muscle fully
    # active; the reward term metabolic = -w_metabolic x it
    w_metabolic: float = 0.0
    w_exo_torque: float = 0.0  # reward term exo_torque = -w x mean over exo torques of (torque / peak)^2
    w_exo_power: float = 0.0  # reward term exo_power = -w x sum of |exo mechanical power| / body mass (W/kg)
    # step-length symmetry: at each heel strike (a foot's contact onset) the step length is the
    # distance between the heels on the ground plane; the reward term step_symmetry = -w x the
    # symmetry index |L - L_other| / mean(L, L_other) of it and the other leg's last step (as
    # atsd3_jax.analysis.gait reports it; 0 until both legs have stepped)
    w_step_symmetry: float = 0.0
    # training wheels (not L2M2019's: none there): a virtual torque on each pelvis rotation (tilt, list,
    # rotation = yaw), -stiffness x angle - damping x rate (N m/rad, N m s/rad; 3 values each, () = 0),
    # from each control step's start and held over its physics steps. A curriculum lowers them to 0
    # (Yu, Turk and Liu 2018's virtual assistant); a walker is judged without them. The 0 of each angle
    # is the upright pelvis facing +x. The planar leg has only the tilt
    assist_stiffness: tuple = ()
    assist_damping: tuple = ()  # the training wheels' damping (N m s/rad) on pelvis tilt, list and yaw; () = 0
    # domain randomisation of the muscles' timing, which the reflex walkers' margins hang on
    # (benchmarks/sim_sensitivity.py): per episode, drawn at reset, on top of env.patient's values.
    # Every muscle's activation and deactivation time constants x a factor U(lo, hi); () = off
    random_activation_time_scale: tuple = ()
    random_excitation_delay: int = 0  # every excitation k control steps late, k uniform in 0..this
    impl: str = "jax"  # MJX implementation (only jax: the force laws are JAX)

    def replace(self, **overrides: Any) -> L2M2019Config:
        return apply_overrides(self, overrides)

    @property
    def assisted(self) -> bool:
        """Whether the env has training wheels (``assist_stiffness`` / ``assist_damping``)."""
        return any(self.assist_stiffness) or any(self.assist_damping)

    @property
    def episode_steps(self) -> int:
        return self.time_limit or (2500 if self.difficulty == 3 else 1000)

    @property
    def velocity_penalty(self) -> float:
        if self.velocity_weight >= 0:
            return self.velocity_weight
        return 3.0 if self.difficulty == 3 else 1.0


def apply_overrides(config, overrides: dict[str, Any] | None):
    """A copy of a frozen config dataclass with fields replaced; unknown keys and wrong types fail."""
    if not overrides:
        return config
    out = replace_fields(config, overrides)
    validate_config(out)
    return out


def validate_config(c) -> None:
    """Raise ValueError / TypeError naming the first impossible value of an ``L2M2019Config``."""
    if isinstance(c, L2M2019Config):
        if c.difficulty not in DIFFICULTY_LEVELS:
            raise ValueError(f"difficulty must be one of 0, 1, 2, 3, got {c.difficulty}")
        if c.ctrl_dt <= 0 or c.time_limit < 0 or not 0.0 < c.init_activation <= 1.0:
            raise ValueError("ctrl_dt must be > 0, time_limit >= 0 and init_activation in (0, 1]")
        if not 0 < c.sim_dt <= c.ctrl_dt:
            raise ValueError(f"sim_dt must be in (0, ctrl_dt = {c.ctrl_dt}], got {c.sim_dt}")
        if c.gait_speed not in SPEED_GROUPS:
            raise ValueError(f"gait_speed must be one of {', '.join(SPEED_GROUPS)}, got {c.gait_speed!r}")
        if c.gait_phase not in ("contact", "clock"):
            raise ValueError(f"gait_phase must be 'contact' or 'clock', got {c.gait_phase!r}")
        if c.gait_reward and not 0.0 < c.gait_G_max < c.alive_reward:
            raise ValueError(
                f"gait_G_max must be > 0 and < alive_reward ({c.alive_reward}) so that an alive step"
                f" earns > 0, got {c.gait_G_max}"
            )
        if c.impl != "jax":
            raise ValueError(f"impl {c.impl!r} is not supported by the leg's force laws (only 'jax')")
        if c.model not in MODELS:
            raise ValueError(f"model must be one of {', '.join(MODELS)}, got {c.model!r}")
        if c.muscle_paths not in MUSCLE_PATHS:
            raise ValueError(f"muscle_paths must be one of {', '.join(MUSCLE_PATHS)}, got {c.muscle_paths!r}")
        if not all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in c.init_pose):
            raise TypeError(f"init_pose must hold numbers, got {c.init_pose!r}")
        if len(c.init_pose) not in (0, INIT_POSE_SIZE) or not all(math.isfinite(v) for v in c.init_pose):
            raise ValueError(f"init_pose must be empty or {INIT_POSE_SIZE} finite numbers, got {c.init_pose!r}")
        if c.init_pose and c.reset_from_gait:
            raise ValueError("init_pose and reset_from_gait both set the reset state: use one")
        validate_patient(c.patient)
        validate_exo(c.exo)
        for name in ("assist_stiffness", "assist_damping"):
            gains = getattr(c, name)
            if len(gains) not in (0, len(ASSISTED)) or not all(isinstance(v, numbers.Real) and v >= 0 for v in gains):
                raise ValueError(f"{name} must be () or {len(ASSISTED)} numbers >= 0 ({', '.join(ASSISTED)}),"
                                 f" got {gains!r}")  # fmt: skip
            if c.model == "planar" and any(gains[1:]):
                raise ValueError(f"{name}: the planar leg has no pelvis list or rotation, got {gains!r}")
        scale = c.random_activation_time_scale
        if (
            len(scale) not in (0, 2)
            or not all(isinstance(v, numbers.Real) and v > 0 for v in scale)
            or (scale and scale[0] > scale[1])
        ):
            raise ValueError(f"random_activation_time_scale must be () or [lo, hi] with 0 < lo <= hi, got {scale!r}")
        if not 0 <= c.random_excitation_delay <= MAX_EXCITATION_DELAY:
            raise ValueError(f"random_excitation_delay must be in 0..{MAX_EXCITATION_DELAY} control steps,"
                             f" got {c.random_excitation_delay}")  # fmt: skip
        for name in ("w_metabolic", "w_exo_torque", "w_exo_power", "w_step_symmetry"):
            if not getattr(c, name) >= 0:
                raise ValueError(f"{name} must be >= 0 (a penalty's weight), got {getattr(c, name)}")


def default_config() -> L2M2019Config:
    return L2M2019Config()

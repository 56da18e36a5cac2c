"""osim-rl's spinal-reflex walking controller (Song & Geyer 2015, as adapted by S. Song) in pure JAX.

A port of osim-rl 3.0.11's ``LocoCtrl`` (``envs/control/loco_reflex_song2019.py``) and
``OsimReflexCtrl`` (``osim/control/osim_loco_reflex_song2019.py``): the sensor data come from
L2M2019's observation (here the env's 339-d vector, read as ``_obs2reflexobs`` reads the obs
dict), the excitations go out in L2M2019's action order (per leg, right then left: HAB, HAD, HFL,
GLU, HAM, RF, VAS, BFSH, GAS, SOL, TA). ``tests/test_reflex.py`` checks it against osim-rl's own
NumPy files on recorded sequences (``benchmarks/reflex_reference.py`` makes the data).

``ReflexController(mode)`` with mode ``"2d"`` (37 parameters; HAB/HAD held at 0.1 and
0.1 Fmax_ADD / Fmax_ABD), ``"3d"`` (46), ``"3d_steer"`` (52: this
project's steering extension, not osim-rl's; see below), ``"3d_yaw"`` (56: steering plus a yaw
torque through the hip ab/adductors; see below) or ``"3d_phase"`` (111: 3d_yaw plus per-phase
excitation offsets). ``init(params) -> ReflexState`` maps osim-rl's
parameter vector to physical values (``set_control_params``) and sets the reset phases (right leg
in stance, left in swing); ``step(state, obs) -> (state, excitations)`` is one control step. Both
are pure, so they jit and vmap over parameter sets and envs.

The quirks of osim-rl 3.0.11 are reproduced by default (``fix_quirks=False``):
- ``alpha_f`` (frontal leg angle) is computed from the hip-abduction *rate* observation;
- ``BFSH_8_PG`` takes the value of the ``BFSH_8_DG`` parameter.
``fix_quirks=True`` uses the hip-abduction angle and ``BFSH_8_PG``'s own parameter. osim-rl's
other two quirks need no port: its ``mode is '2D'`` identity tests (Python strings) and its reward
crash at the 10 s limit are not controller behaviour.

Steering (``"3d_steer"``): osim-rl's controller senses no yaw, and the 3-D leg (no hip rotation)
drifts off its heading and falls. The six extra parameters feed the heading error ``e`` (the
angle of the target velocity at the pelvis in the body frame: the centre of the observed map) and
the yaw rate ``w`` (pelvis ``vel[5]``) into the three frontal/sagittal placement targets, with
opposite signs on the two legs: the swing leg angle target ``alpha_tgt += sign * (k_P e - k_D w)``,
the frontal placement target ``alpha_tgt_f`` likewise, and the stance roll target ``theta_tgt_f``.
All six at 0 give the ``"3d"`` controller exactly (tested).

Yaw torque (``"3d_yaw"``, this project's): the model has no hip rotation, but its hip adduction
axis turns with hip flexion (MuJoCo and OpenSim apply the flexion first), so with the hip flexed by
``phi`` an adduction torque has a vertical component ``sin(phi)`` on the pelvis, of opposite sign on
the two legs. Four more parameters ask each leg's ab/adductors for the yaw torque
``k_P e - k_D w`` (stance and swing gains apart): excitation ``u = -sign * sin(phi) * (k_P e - k_D w)``
goes to HAD where positive and to HAB where negative. With the four at 0 it is ``"3d_steer"``
exactly (tested). This is the controller's own version of the pelvis yaw wheels
(``env.assist_stiffness``), which it is designed to replace.

Phase offsets (``"3d_phase"``, this project's, 111: 3d_yaw plus 55): the reflexes set each muscle's
excitation from sensed state alone, and the gait they settle in is theirs (issue 33: the knee
hyperextended in stance and over-flexed in swing, no push-off). 3d_phase adds to each of the 11
muscles' excitations a constant per part of the gait cycle, before the clip to [0.01, 1]: loading
(stance before the other foot lifts), single support, pre-swing (the controller's swing
initiation, both feet down), early swing (its knee-flexion phase) and late swing;
``FEEDFORWARD_SCALE`` excitation per parameter unit, bounds +/-3. With the 55 at 0 it is
``"3d_yaw"`` exactly (tested).
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from atsd3_jax.config import PARAMS_DIR, REFLEX_PARAM_COUNT, shipped_params_path
from envs.l2m2019 import LEG_OBS_SIZE, MAP_SIZE, PELVIS_OBS_SIZE

# LocoCtrl.cp_keys, and set_control_params' map from parameter p to the physical value
# scale * p + offset (angles in rad).
_DEG = np.pi / 180.0
MUSCLES = ("HAB", "HAD", "HFL", "GLU", "HAM", "RF", "VAS", "BFSH", "GAS", "SOL", "TA")  # per leg, L2M2019's order
# 3d_phase: the five parts of the gait cycle that the controller's phase flags tell apart, and
# the excitation per parameter unit of each muscle's constant offset in each of them
GAIT_PHASES = ("loading", "single_support", "pre_swing", "early_swing", "late_swing")
FEEDFORWARD_SCALE = 0.1
PARAM_MAP: tuple[tuple[str, float, float], ...] = (
    ("theta_tgt", 10 * _DEG, 0.0), ("c0", 20 * _DEG, 55 * _DEG), ("cv", 2 * _DEG, 0.0),
    ("alpha_delta", 5 * _DEG, 0.0), ("knee_sw_tgt", 20 * _DEG, 120 * _DEG), ("knee_tgt", 15 * _DEG, 160 * _DEG),
    ("knee_off_st", 10 * _DEG, 165 * _DEG), ("ankle_tgt", 20 * _DEG, 60 * _DEG),
    ("HFL_3_PG", 2.0, 0.0), ("HFL_3_DG", 1.0, 0.0), ("HFL_6_PG", 1.0, 0.0), ("HFL_6_DG", 0.1, 0.0),
    ("HFL_10_PG", 1.0, 0.0),
    ("GLU_3_PG", 2.0, 0.0), ("GLU_3_DG", 0.5, 0.0), ("GLU_6_PG", 1.0, 0.0), ("GLU_6_DG", 0.1, 0.0),
    ("GLU_10_PG", 0.5, 0.0),
    ("HAM_3_GLU", 1.0, 0.0), ("HAM_9_PG", 2.0, 0.0),
    ("RF_1_FG", 0.3, 0.0), ("RF_8_DG_knee", 0.1, 0.0),
    ("VAS_1_FG", 1.0, 0.0), ("VAS_2_PG", 2.0, 0.0), ("VAS_10_PG", 0.3, 0.0),
    ("BFSH_2_PG", 2.0, 0.0), ("BFSH_7_DG_alpha", 0.2, 0.0), ("BFSH_7_PG", 2.0, 0.0), ("BFSH_8_DG", 1.0, 0.0),
    ("BFSH_8_PG", 1.0, 0.0), ("BFSH_9_G_HAM", 2.0, 0.0), ("BFSH_9_HAM0", 0.3, 0.0), ("BFSH_10_PG", 2.0, 0.0),
    ("GAS_2_FG", 1.2, 0.0),
    ("SOL_1_FG", 1.2, 0.0),
    ("TA_5_PG", 2.0, 0.0), ("TA_5_G_SOL", 0.5, 0.0),
    ("theta_tgt_f", 5 * _DEG, 0.0), ("c0_f", 20 * _DEG, 60 * _DEG), ("cv_f", 10 * _DEG, 0.0),
    ("HAB_3_PG", 10.0, 0.0), ("HAB_3_DG", 1.0, 0.0), ("HAB_6_PG", 2.0, 0.0),
    ("HAD_3_PG", 2.0, 0.0), ("HAD_3_DG", 0.3, 0.0), ("HAD_6_PG", 2.0, 0.0),
    # 3d_steer: rad of target offset per rad of heading error (P) and per rad/s of yaw rate (D)
    ("yaw_alpha_PG", 0.5, 0.0), ("yaw_alpha_DG", 0.25, 0.0), ("yaw_f_PG", 0.5, 0.0), ("yaw_f_DG", 0.25, 0.0),
    ("yaw_roll_PG", 0.25, 0.0), ("yaw_roll_DG", 0.1, 0.0),
    # 3d_yaw: ab/adductor excitation per rad of heading error (P) and per rad/s of yaw rate (D), x sin(hip flexion)
    ("yaw_hip_st_PG", 1.0, 0.0), ("yaw_hip_st_DG", 0.25, 0.0), ("yaw_hip_sw_PG", 1.0, 0.0),
    ("yaw_hip_sw_DG", 0.25, 0.0),
    # 3d_phase: excitation offset of each muscle in each part of the gait cycle
    *((f"ff_{muscle}_{phase}", FEEDFORWARD_SCALE, 0.0) for muscle in MUSCLES for phase in GAIT_PHASES),
)  # fmt: skip
PARAM_NAMES = tuple(name for name, _, _ in PARAM_MAP)
NUM_PARAMS = REFLEX_PARAM_COUNT
PARAMS_INDEX = {name: k for k, name in enumerate(PARAM_NAMES)}
# LocoCtrl.par_space: bounds in parameter units (what osim-rl's CMA-ES would respect).
_FEEDFORWARD_COUNT = len(MUSCLES) * len(GAIT_PHASES)
PARAM_LOWER = np.array([0.0, -1.0, 0.0, 0.0, -2.0, -90 / 15, -1.0] + [0.0] * 39 + [-3.0] * 10
                       + [-3.0] * _FEEDFORWARD_COUNT)  # fmt: skip
PARAM_UPPER = np.array([6.0, 3.0, 5.0, 3.0, 3.0, 20 / 15, 15 / 10] + [3.0] * 30 + [2.0] + [3.0] * 8 + [3.0] * 10
                       + [3.0] * _FEEDFORWARD_COUNT)  # fmt: skip
STEERING = tuple(range(NUM_PARAMS["3d"], NUM_PARAMS["3d_steer"]))  # the 3d_steer extension's indices
YAW_TORQUE = tuple(range(NUM_PARAMS["3d_steer"], NUM_PARAMS["3d_yaw"]))  # 3d_yaw's four more
FEEDFORWARD = tuple(range(NUM_PARAMS["3d_yaw"], NUM_PARAMS["3d_phase"]))  # 3d_phase's 55 offsets
assert len(PARAM_MAP) == len(PARAM_LOWER) == len(PARAM_UPPER) == NUM_PARAMS["3d_phase"]


def extension_indices(mode: str) -> tuple[int, ...]:
    """The indices of this project's steering and yaw-torque parameters beyond osim-rl's 3-D 46 in
    ``mode`` (none for 2d/3d; 3d_phase's phase offsets are ``FEEDFORWARD``)."""
    return tuple(range(NUM_PARAMS["3d"], max(NUM_PARAMS["3d"], min(NUM_PARAMS[mode], NUM_PARAMS["3d_yaw"]))))


# OsimReflexCtrl's 2-D hip ab/adduction excitations.
FMAX_ABD, FMAX_ADD = 4460.290481, 3931.8
PLANAR_HAB, PLANAR_HAD = 0.1, 0.1 * FMAX_ADD / FMAX_ABD
PRE_STIM = 0.01

PHASES = ("ph_st", "ph_st_csw", "ph_st_sw0", "ph_st_st", "ph_sw", "ph_sw_flex_k", "ph_sw_hold_k",
          "ph_sw_stop_l", "ph_sw_hold_l")  # fmt: skip


@struct.dataclass
class ReflexState:
    """Per-leg ([2]: right, left) phase flags and contact memory, plus the physical control values."""

    control: jax.Array  # [2 legs, 46 / 52 / 56 / 111] set_control_params' values (the 2-D tail unused)
    in_contact: jax.Array  # [2] bool: contact at the previous step
    phase: jax.Array  # [2, 9] bool, PHASES order


def load_params(name_or_path: str | Path) -> np.ndarray:
    """A parameter vector in osim-rl's text format (one value a line): a shipped set by name
    (``params_2D``, ``params_3D_init``, ...: ``atsd3_jax/data/``) or a file path."""
    path = shipped_params_path(name_or_path)
    if not path.is_file():
        shipped = ", ".join(sorted(p.stem for p in PARAMS_DIR.glob("params_*.txt")))
        raise FileNotFoundError(f"reflex parameter file {str(path)!r} not found (shipped sets: {shipped})")
    return np.loadtxt(path, ndmin=1)


def save_params(path: str | Path, params) -> None:
    """Write a parameter vector as osim-rl does (``np.savetxt``), so osim-rl's controller reads it unchanged."""
    np.savetxt(path, np.asarray(params, dtype=np.float64))


class ReflexController:
    """osim-rl 3.0.11's reflex controller (``mode`` 2d, 3d) or this project's extensions (3d_steer,
    3d_yaw, 3d_phase)."""

    def __init__(self, mode: str = "3d", fix_quirks: bool = False):
        mode = str(mode).lower()
        if mode not in NUM_PARAMS:
            raise ValueError(f"reflex mode must be one of {', '.join(NUM_PARAMS)}, got {mode!r}")
        self.mode = mode
        self.frontal = mode != "2d"  # HAB/HAD from the frontal reflexes
        self.steering = mode in ("3d_steer", "3d_yaw", "3d_phase")
        self.yaw_torque = mode in ("3d_yaw", "3d_phase")
        self.feedforward = mode == "3d_phase"
        self.num_params = NUM_PARAMS[mode]
        self.fix_quirks = fix_quirks
        n = self.num_params
        scale = np.array([s for _, s, _ in PARAM_MAP])
        offset = np.array([o for _, _, o in PARAM_MAP])
        source = np.arange(len(PARAM_MAP))
        if not fix_quirks:
            source[PARAMS_INDEX["BFSH_8_PG"]] = PARAMS_INDEX["BFSH_8_DG"]
        self._scale, self._offset = scale[:n], offset[:n]
        self._source = source[:n]
        self._width = max(n, NUM_PARAMS["3d"])  # control values held (46 as before the steering extension)

    def check_params(self, params) -> None:
        """ValueError unless ``params`` holds ``num_params`` (or 2x, per leg) finite values.

        Shapes are checked always; values only when they are concrete (not inside a trace)."""
        shape = np.shape(params)
        n = self.num_params
        if shape[-1:] not in ((n,), (2 * n,)):
            raise ValueError(
                f"the {self.mode} reflex controller takes {n} parameters (or {2 * n}: one set per leg), "
                f"got shape {shape}"
            )
        if not isinstance(params, jax.core.Tracer) and not np.all(np.isfinite(np.asarray(params))):
            raise ValueError("reflex parameters must be finite; got NaN or inf at index "
                             f"{np.flatnonzero(~np.isfinite(np.asarray(params).reshape(-1))).tolist()}")  # fmt: skip

    def control_values(self, params) -> jax.Array:
        """set_control_params: the physical control values [2 legs, 46 or 52] of a parameter vector
        [num_params] (both legs) or [2 * num_params] (right, then left); affine in ``params``."""
        p = jnp.asarray(params, jnp.float32).reshape(-1, self.num_params)
        p = jnp.broadcast_to(p, (2, self.num_params))
        values = p[:, self._source] * self._scale + self._offset
        return jnp.zeros((2, self._width), jnp.float32).at[:, : self.num_params].set(values)

    def init(self, params) -> ReflexState:
        """The reset state (LocoCtrl.reset) for a parameter vector [num_params] or [2 * num_params]."""
        self.check_params(params)
        control = self.control_values(params)
        phase = np.zeros((2, len(PHASES)), bool)
        phase[0, PHASES.index("ph_st")] = True
        phase[1, PHASES.index("ph_sw")] = phase[1, PHASES.index("ph_sw_flex_k")] = True
        return ReflexState(control, jnp.array([True, False]), jnp.asarray(phase))

    def sensors(self, obs: jax.Array) -> dict[str, jax.Array]:
        """OsimReflexCtrl._obs2reflexobs on the env's observation vector; per-leg values are [2]."""
        obs = jnp.asarray(obs, jnp.float32)
        p = MAP_SIZE  # pelvis: height, pitch, roll, v_forward, v_leftward, v_up, pitch, roll, yaw rates
        legs = obs[p + PELVIS_OBS_SIZE : p + PELVIS_OBS_SIZE + 2 * LEG_OBS_SIZE].reshape(2, LEG_OBS_SIZE)
        load = legs[:, 2]  # vertical GRF / body weight
        joint, rate = legs[:, 3:7], legs[:, 7:11]  # hip_abd, hip, knee, ankle
        force = legs[:, 11::3]  # fiber force / Fmax, L2M muscle order
        phi_hip, phi_knee = joint[:, 1] + np.pi, joint[:, 2] + np.pi
        dphi_knee = rate[:, 2]
        abduction = joint[:, 0] if self.fix_quirks else rate[:, 0]
        contact = load > 0.1
        centre = MAP_SIZE // 4  # the [2, 11, 11] map's centre cell [c, 5, 5] for c = 0 (forward)
        return {
            "heading_error": jnp.arctan2(obs[MAP_SIZE // 2 + centre], obs[centre]),  # target's angle, left +
            "yaw_rate": obs[p + 8],
            "theta": obs[jnp.array([p + 2, p + 1])],  # roll, pitch
            "d_pos": obs[p + 3 : p + 5],  # forward, leftward
            "dtheta": obs[jnp.array([p + 7, p + 6])],  # roll rate, pitch rate
            "load_ipsi": load,
            "load_contra": load[::-1],
            "contact_ipsi": contact,
            "contact_contra": contact[::-1],
            "phi_hip": phi_hip,
            "phi_knee": phi_knee,
            "phi_ankle": joint[:, 3] + 0.5 * np.pi,
            "dphi_knee": dphi_knee,
            "alpha": phi_hip - 0.5 * phi_knee,
            "dalpha": rate[:, 1] - 0.5 * dphi_knee,
            "alpha_f": -abduction + 0.5 * np.pi,
            "F_RF": force[:, 5],
            "F_VAS": force[:, 6],
            "F_GAS": force[:, 8],
            "F_SOL": force[:, 9],
        }

    def step(self, state: ReflexState, obs: jax.Array) -> tuple[ReflexState, jax.Array]:
        """One control step (OsimReflexCtrl.update): new state and the 22 excitations."""
        s = self.sensors(obs)
        cp = {name: state.control[:, k] for k, name in enumerate(PARAM_NAMES[: self._width])}
        brain = self._brain_control(s, cp)
        in_contact, phase = self._update_phase(state.in_contact, state.phase, s, brain, cp)
        stim = self._spinal_control(phase, s, cp, brain)
        return ReflexState(state.control, in_contact, phase), stim

    # -- LocoCtrl -------------------------------------------------------------------------------
    def _brain_control(self, s, cp) -> dict[str, jax.Array]:
        sign = jnp.array([1.0, -1.0])  # right, left (LocoCtrl's sign_frontral)
        alpha_tgt = cp["c0"] - cp["cv"] * s["d_pos"][0] - s["theta"][1]
        both = s["contact_ipsi"][0] & s["contact_ipsi"][1]
        if self.steering:
            alpha_tgt = alpha_tgt + sign * self._turn(s, cp, "yaw_alpha")
        delta = s["alpha"] - alpha_tgt
        right_swings = delta[0] > delta[1]
        brain = {
            "alpha_tgt": alpha_tgt,
            "hip_tgt": alpha_tgt + 0.5 * cp["knee_tgt"],
            "swing_init": jnp.stack([both & right_swings, both & ~right_swings]),
        }
        if self.frontal:
            brain["alpha_tgt_f"] = cp["c0_f"] + sign * cp["cv_f"] * s["d_pos"][1] - sign * s["theta"][0]
            brain["theta_tgt_f"] = cp["theta_tgt_f"]
        if self.steering:
            brain["alpha_tgt_f"] = brain["alpha_tgt_f"] + sign * self._turn(s, cp, "yaw_f")
            brain["theta_tgt_f"] = brain["theta_tgt_f"] + sign * self._turn(s, cp, "yaw_roll")
        return brain

    @staticmethod
    def _turn(s, cp, name: str) -> jax.Array:
        """A steering term: P on the heading error minus D on the yaw rate, per leg ([2])."""
        return cp[f"{name}_PG"] * s["heading_error"] - cp[f"{name}_DG"] * s["yaw_rate"]

    def _update_phase(self, in_contact, phase, s, brain, cp):
        """LocoCtrl._update_spinal_control_phase for both legs, in its order of tests."""
        ph = {name: phase[:, k] for k, name in enumerate(PHASES)}
        contact = s["contact_ipsi"]
        touch = ~in_contact & contact
        ph["ph_st"] = ph["ph_st"] | touch
        for name in ("ph_sw", "ph_sw_flex_k", "ph_sw_hold_k", "ph_sw_stop_l", "ph_sw_hold_l"):
            ph[name] = ph[name] & ~touch
        stance = ph["ph_st"]
        ph["ph_st_csw"] = jnp.where(stance, ~s["contact_contra"], ph["ph_st_csw"])
        ph["ph_st_sw0"] = jnp.where(stance, brain["swing_init"], ph["ph_st_sw0"])
        ph["ph_st_st"] = jnp.where(stance, ~ph["ph_st_sw0"], ph["ph_st_st"])
        lift = in_contact & ~contact
        for name in ("ph_st", "ph_st_csw", "ph_st_sw0", "ph_st_st"):
            ph[name] = ph[name] & ~lift
        ph["ph_sw"] = ph["ph_sw"] | lift
        ph["ph_sw_flex_k"] = ph["ph_sw_flex_k"] | lift
        swing, flexing = ph["ph_sw"], ph["ph_sw_flex_k"]
        alpha_tgt = brain["alpha_tgt"]
        knee_flexed = swing & flexing & (s["phi_knee"] < cp["knee_sw_tgt"])
        ph["ph_sw_flex_k"] = ph["ph_sw_flex_k"] & ~knee_flexed
        hold_k = ph["ph_sw_hold_k"] | knee_flexed
        later = swing & ~flexing  # the else branch runs on the flag's value before this step's test
        hold_k = hold_k & ~(later & (s["alpha"] < alpha_tgt))
        ph["ph_sw_hold_k"] = hold_k
        ph["ph_sw_stop_l"] = ph["ph_sw_stop_l"] | (later & (s["alpha"] < alpha_tgt + cp["alpha_delta"]))
        ph["ph_sw_hold_l"] = ph["ph_sw_hold_l"] | (later & ph["ph_sw_stop_l"] & (s["dalpha"] > 0))
        return contact, jnp.stack([ph[name] for name in PHASES], axis=1)

    def _spinal_control(self, phase, s, cp, brain) -> jax.Array:
        """LocoCtrl.spinal_control_leg for both legs -> [22] excitations (OsimReflexCtrl's order)."""
        f = {name: phase[:, k].astype(jnp.float32) for k, name in enumerate(PHASES)}
        relu = jax.nn.relu
        theta, dtheta = s["theta"][1], s["dtheta"][1]
        alpha, dalpha = s["alpha"], s["dalpha"]
        load, load_c = s["load_ipsi"], s["load_contra"]
        alpha_tgt, hip_tgt = brain["alpha_tgt"], brain["hip_tgt"]
        knee_tgt, knee_sw_tgt, knee_off_st = cp["knee_tgt"], cp["knee_sw_tgt"], cp["knee_off_st"]
        st, sw, sw0, st_st = f["ph_st"], f["ph_sw"], f["ph_st_sw0"], f["ph_st_st"]
        swing_drive = sw0 * load_c + sw  # (ph_st_sw0 * load_contra + ph_sw)
        stance_hold = st_st + sw0 * (1 - load_c)  # (ph_st_st + ph_st_sw0 * (1 - load_contra))
        hold_l = f["ph_sw_hold_l"]
        stim = {}
        if self.frontal:
            sign = jnp.array([1.0, -1.0])
            theta_f, dtheta_f = sign * s["theta"][0], sign * s["dtheta"][0]
            err_f = theta_f - brain["theta_tgt_f"]
            leg_f = s["alpha_f"] - brain["alpha_tgt_f"]
            stim["HAB"] = st * load * relu(-cp["HAB_3_PG"] * err_f - cp["HAB_3_DG"] * dtheta_f) + swing_drive * relu(
                cp["HAB_6_PG"] * leg_f
            )
            stim["HAD"] = st * load * relu(cp["HAD_3_PG"] * err_f + cp["HAD_3_DG"] * dtheta_f) + swing_drive * relu(
                -cp["HAD_6_PG"] * leg_f
            )
            if self.yaw_torque:
                flexion = jnp.sin(s["phi_hip"] - np.pi)  # sin of the hip flexion angle
                asked = st * self._turn(s, cp, "yaw_hip_st") + sw * self._turn(s, cp, "yaw_hip_sw")
                u = -sign * flexion * asked
                stim["HAD"] = stim["HAD"] + relu(u)
                stim["HAB"] = stim["HAB"] + relu(-u)
        err = theta - cp["theta_tgt"]
        s_hfl_3 = st * load * relu(-cp["HFL_3_PG"] * err - cp["HFL_3_DG"] * dtheta)
        s_hfl_6 = swing_drive * relu(cp["HFL_6_PG"] * (alpha - alpha_tgt) + cp["HFL_6_DG"] * dalpha)
        s_hfl_10 = hold_l * relu(cp["HFL_10_PG"] * (s["phi_hip"] - hip_tgt))
        stim["HFL"] = PRE_STIM + s_hfl_3 + s_hfl_6 + s_hfl_10
        s_glu_3 = st * load * relu(cp["GLU_3_PG"] * err + cp["GLU_3_DG"] * dtheta)
        s_glu_6 = swing_drive * relu(-cp["GLU_6_PG"] * (alpha - alpha_tgt) - cp["GLU_6_DG"] * dalpha)
        s_glu_10 = hold_l * relu(-cp["GLU_10_PG"] * (s["phi_hip"] - hip_tgt))
        stim["GLU"] = PRE_STIM + s_glu_3 + s_glu_6 + s_glu_10
        s_ham_9 = f["ph_sw_stop_l"] * relu(-cp["HAM_9_PG"] * (alpha - (alpha_tgt + cp["alpha_delta"])))
        stim["HAM"] = PRE_STIM + cp["HAM_3_GLU"] * s_glu_3 + s_ham_9
        s_rf_1 = stance_hold * relu(cp["RF_1_FG"] * s["F_RF"])
        s_rf_8 = f["ph_sw_hold_k"] * relu(-cp["RF_8_DG_knee"] * s["dphi_knee"])
        stim["RF"] = PRE_STIM + s_rf_1 + s_rf_8
        s_vas_1 = stance_hold * relu(cp["VAS_1_FG"] * s["F_VAS"])
        s_vas_2 = -stance_hold * relu(cp["VAS_2_PG"] * (s["phi_knee"] - knee_off_st))
        s_vas_10 = hold_l * relu(-cp["VAS_10_PG"] * (s["phi_knee"] - knee_tgt))
        stim["VAS"] = PRE_STIM + s_vas_1 + s_vas_2 + s_vas_10
        s_bfsh_2 = stance_hold * relu(cp["BFSH_2_PG"] * (s["phi_knee"] - knee_off_st))
        s_bfsh_7 = (sw0 * load_c + f["ph_sw_flex_k"]) * relu(
            -cp["BFSH_7_DG_alpha"] * dalpha + cp["BFSH_7_PG"] * (s["phi_knee"] - knee_sw_tgt)
        )
        s_bfsh_8 = f["ph_sw_hold_k"] * relu(
            cp["BFSH_8_DG"] * (s["dphi_knee"] - knee_off_st) * cp["BFSH_8_PG"] * (alpha - alpha_tgt)
        )
        s_bfsh_9 = relu(cp["BFSH_9_G_HAM"] * (s_ham_9 - cp["BFSH_9_HAM0"]))
        s_bfsh_10 = hold_l * relu(cp["BFSH_10_PG"] * (s["phi_knee"] - knee_tgt))
        stim["BFSH"] = PRE_STIM + s_bfsh_2 + s_bfsh_7 + s_bfsh_8 + s_bfsh_9 + s_bfsh_10
        stim["GAS"] = PRE_STIM + st * relu(cp["GAS_2_FG"] * s["F_GAS"])
        s_sol_1 = st * relu(cp["SOL_1_FG"] * s["F_SOL"])
        stim["SOL"] = PRE_STIM + s_sol_1
        s_ta_5 = relu(cp["TA_5_PG"] * (s["phi_ankle"] - cp["ankle_tgt"]))
        stim["TA"] = PRE_STIM + s_ta_5 - st * relu(cp["TA_5_G_SOL"] * s_sol_1)
        if self.feedforward:
            csw, flex_k = f["ph_st_csw"], f["ph_sw_flex_k"]
            part = {"loading": st * st_st * (1 - csw), "single_support": st * csw, "pre_swing": st * sw0,
                    "early_swing": sw * flex_k, "late_swing": sw * (1 - flex_k)}  # fmt: skip
            for muscle in MUSCLES:
                stim[muscle] = stim[muscle] + sum(part[p] * cp[f"ff_{muscle}_{p}"] for p in GAIT_PHASES)
        stim = {k: jnp.clip(v, 0.01, 1.0) for k, v in stim.items()}
        if self.mode == "2d":
            stim["HAB"] = jnp.full(2, PLANAR_HAB, jnp.float32)
            stim["HAD"] = jnp.full(2, PLANAR_HAD, jnp.float32)
        return jnp.stack([stim[k] for k in MUSCLES], axis=1).reshape(-1)

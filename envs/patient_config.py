"""Patients and exoskeletons of the L2M2019 env: ``PatientConfig``, ``ExoConfig``, their named
presets and checks, free of JAX and MuJoCo (``envs.impairment`` and ``envs.exoskeleton`` apply them).

Per-muscle values are lists of ``"SELECTOR=value"`` entries; later entries override earlier ones
for the muscles they name, and muscles no entry names keep the default (1 for scales, 0 for
delays and gains). A selector is
- ``all``, ``r`` or ``l``: every muscle, of both legs or of one;
- a muscle label (``MUSCLE_LABELS``: HAB, HAD, HFL, GLU, HAM, RF, VAS, BFSH, GAS, SOL, TA), on
  both legs, or with ``_r`` / ``_l`` on one (``SOL_r``);
- a functional group (``MUSCLE_GROUPS``: ``plantarflexors`` = GAS + SOL, ...), with or without
  ``_r`` / ``_l``.
For example ``strength: [r=0.5, SOL_r=0.3]``: every right-leg muscle at half its maximum
isometric force, the right soleus at 30 %.

A config key given a preset's name (``env.patient: weak_plantarflexors``, ``env.exo: ankle``)
takes that preset's values; dotted keys given with it (``env.patient.strength=[...]``) apply on top.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

# osim-rl's per-leg muscle labels, in its action / observation order (right leg, then left).
MUSCLE_LABELS = ("HAB", "HAD", "HFL", "GLU", "HAM", "RF", "VAS", "BFSH", "GAS", "SOL", "TA")
SIDES = ("r", "l")
# Functional groups by the joint action of each muscle-tendon unit (biarticular ones in two).
MUSCLE_GROUPS = {
    "hip_abductors": ("HAB",),
    "hip_adductors": ("HAD",),
    "hip_flexors": ("HFL", "RF"),
    "hip_extensors": ("GLU", "HAM"),
    "knee_extensors": ("RF", "VAS"),
    "knee_flexors": ("HAM", "BFSH", "GAS"),
    "plantarflexors": ("GAS", "SOL"),
    "dorsiflexors": ("TA",),
}
MAX_EXCITATION_DELAY = 20  # control steps (0.2 s at ctrl_dt 0.01): the env's excitation buffer
MAX_STRENGTH = 5.0  # Fmax scale bound (a strengthened muscle; not a model of anything measured)
EXO_JOINTS = ("hip", "knee", "ankle")  # hip flexion, knee flexion, ankle dorsiflexion
EXO_SIDES = ("both", "r", "l")


def muscle_index(selector: str) -> list[int]:
    """Action-order indices (0-21: right leg's 11, then left's) of the muscles ``selector`` names."""
    if selector == "all":
        return list(range(2 * len(MUSCLE_LABELS)))
    if selector in SIDES:
        k = SIDES.index(selector)
        return list(range(k * len(MUSCLE_LABELS), (k + 1) * len(MUSCLE_LABELS)))
    name, side = selector, None
    if selector[-2:] in ("_r", "_l"):
        name, side = selector[:-2], selector[-1]
    labels = MUSCLE_GROUPS.get(name, (name,) if name in MUSCLE_LABELS else None)
    if labels is None:
        raise ValueError(
            f"unknown muscle selector {selector!r}; use all, r, l, a muscle label ({', '.join(MUSCLE_LABELS)})"
            f" or a group ({', '.join(MUSCLE_GROUPS)}), optionally with _r or _l"
        )
    sides = (side,) if side else SIDES
    return [SIDES.index(s) * len(MUSCLE_LABELS) + MUSCLE_LABELS.index(m) for s in sides for m in labels]


def muscle_values(key: str, entries: tuple, default: float, *, integer: bool = False,
                  low: float = 0.0, high: float = np.inf, low_open: bool = False) -> np.ndarray:  # fmt: skip
    """[22] per-muscle values (action order) of ``"SELECTOR=value"`` entries; ValueError naming
    ``key`` for a malformed entry or a value outside [low, high] ((low, high] with ``low_open``)."""
    out = np.full(2 * len(MUSCLE_LABELS), default, np.float64)
    for entry in entries:
        selector, sep, text = str(entry).partition("=")
        if not sep:
            raise ValueError(f"{key}: entry {entry!r} is not SELECTOR=value")
        try:
            index = muscle_index(selector.strip())
        except ValueError as e:
            raise ValueError(f"{key}: {e}") from None
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            kind = "an integer" if integer else "a number"
            raise ValueError(f"{key}: the value of {entry!r} is not {kind}") from None
        if not np.isfinite(value) or value > high or value < low or (low_open and value == low):
            bounds = f"{'(' if low_open else '['}{low:g}, {high:g}]"
            raise ValueError(f"{key}: {entry!r} is outside {bounds}")
        out[index] = value
    return out


@dataclass(frozen=True)
class PatientConfig:
    """An impaired leg (``envs.impairment``); the defaults are the healthy L2M2019 leg."""

    name: str = "healthy"  # the preset it came from, or your own label (reports name it)
    # maximum isometric force scale per muscle, in (0, 5]: weakness below 1 (the force-length,
    # force-velocity and tendon curves are normalised, so the force at a given state scales with it)
    strength: tuple = ()
    # scale of both activation and deactivation time constants per muscle (> 0): slowed above 1
    activation_time_scale: tuple = ()
    # excitation delay per muscle, in control steps (0-20): the muscle receives the excitation
    # commanded this many steps before (a slowed descending drive)
    excitation_delay: tuple = ()
    # spasticity (Lance 1980: a velocity-dependent increase in stretch reflexes): excitation added
    # per muscle = gain x max(0, fiber lengthening velocity / lopt - spasticity_threshold), on the
    # fiber velocity the observation reports (one control step of reflex latency); gain >= 0
    spasticity_gain: tuple = ()
    spasticity_threshold: float = 0.2  # optimal fiber lengths per second, >= 0

    def strength_scale(self) -> np.ndarray:
        return muscle_values("env.patient.strength", self.strength, 1.0, low=0.0, high=MAX_STRENGTH, low_open=True)

    def time_constant_scale(self) -> np.ndarray:
        return muscle_values("env.patient.activation_time_scale", self.activation_time_scale, 1.0,
                             low=0.0, high=100.0, low_open=True)  # fmt: skip

    def delay_steps(self) -> np.ndarray:
        delay = muscle_values("env.patient.excitation_delay", self.excitation_delay, 0.0, integer=True,
                              high=MAX_EXCITATION_DELAY)  # fmt: skip
        return delay.astype(np.int32)

    def spasticity_gains(self) -> np.ndarray:
        return muscle_values("env.patient.spasticity_gain", self.spasticity_gain, 0.0, high=100.0)

    @property
    def impaired(self) -> bool:
        return bool(self.strength or self.activation_time_scale or self.excitation_delay or self.spasticity_gain)

    @classmethod
    def preset(cls, name: str) -> PatientConfig:
        return _preset(PATIENT_PRESETS, name, "patient")


# Named patients, each the clinical picture it stands for.
PATIENT_PRESETS = {
    # The L2M2019 leg as osim-rl ships it.
    "healthy": PatientConfig(),
    # Plantarflexor weakness (gastrocnemius and soleus at 40 % of their force, both legs), as after
    # Achilles tendon rupture, in Charcot-Marie-Tooth disease or with calf sarcopenia: weak push-off
    # in late stance, a shorter step and a slower gait. The example impairment; simulated
    # gait is most sensitive to weakness of the plantarflexors, hip abductors and hip flexors
    # (van der Krogt et al. 2012, Gait Posture 36:113).
    "weak_plantarflexors": PatientConfig(name="weak_plantarflexors", strength=("plantarflexors=0.4",)),
    # Right hemiparesis after a stroke: every right-leg muscle at 50 % of its force, the right leg's
    # descending drive 20 ms late (2 control steps) with activation and deactivation 1.5x slower,
    # and spasticity of the right plantarflexors (velocity-dependent stretch reflex, gain 0.5 per
    # lopt/s above 0.2 lopt/s). The magnitudes are this project's choice, set to give a clearly
    # impaired side, not fitted to a patient.
    "hemiparetic_right": PatientConfig(
        name="hemiparetic_right",
        strength=("r=0.5",),
        activation_time_scale=("r=1.5",),
        excitation_delay=("r=2",),
        spasticity_gain=("plantarflexors_r=0.5",),
    ),
    # An older adult: muscles 30 % weaker (isometric knee-extensor torque 31 % lower at 64-77 years
    # than at 19-27, Muscle & Nerve 2009, doi:10.1002/mus.21233) and activation and deactivation
    # 1.5x slower on every muscle (this project's choice for the slowed activation the preset names).
    "slow_activation_elderly": PatientConfig(
        name="slow_activation_elderly", strength=("all=0.7",), activation_time_scale=("all=1.5",)
    ),
}


@dataclass(frozen=True)
class ExoConfig:
    """A powered exoskeleton on the leg (``envs.exoskeleton``): torque actuators at hip flexion,
    knee and ankle, torques positive in flexion / dorsiflexion (the clinical signs)."""

    name: str = "none"  # the preset it came from, or your own label
    joints: tuple = ()  # actuated joints, of hip, knee, ankle; () = no exoskeleton
    side: str = "both"  # both, r or l: the legs that wear it
    peak_torque_hip: float = 60.0  # N m, the command's full scale
    peak_torque_knee: float = 60.0  # N m
    peak_torque_ankle: float = 80.0  # N m
    # N m/s: the torque moves at most this far per second towards its command (a motor and
    # transmission's bandwidth); 1000 reaches the ankle's peak from 0 in 0.08 s
    torque_rate_limit: float = 1000.0
    # strength-restoring base assistance: each torque's target starts from this gain x the joint
    # moment the patient's lost strength would add at the current state, sum over muscles of
    # (1 - s) / s x the muscle's moment (a virtual healthy muscle; proportional myoelectric
    # control estimates the same from EMG); the command adds to it. 0: none (a healthy leg has none)
    strength_assist_gain: float = 0.0
    # muscle-proportional base assistance (proportional myoelectric control, Sawicki & Ferris 2009,
    # J Exp Biol 212:21-31, on the muscles' force rather than their EMG): each torque's target
    # starts from this gain x the joint moment the muscles themselves make at the current state,
    # so the joint's muscles act as if 1 + gain x as strong. 0: none
    moment_assist_gain: float = 0.0
    # added masses (kg), distributed like the segment they ride on (its centre of mass and radii of
    # gyration kept). The defaults split the 13.5 kg that Bryan et al. 2020's hip-knee-ankle
    # exoskeleton emulator
    # (IJRR, doi:10.1177/0278364920961452) puts on its wearer: 3.5 kg at the pelvis, per leg 2.5 thigh, 2.0 shank
    # and 0.5 foot (the split is this project's). A segment carries its mass when a joint it spans
    # is actuated on its side: pelvis (hip, either side), thigh (hip, knee), shank (knee, ankle),
    # foot (ankle).
    mass_pelvis: float = 3.5  # kg at the pelvis (waist frame and hip motors)
    mass_thigh: float = 2.5  # kg per equipped thigh
    mass_shank: float = 2.0  # kg per equipped shank
    mass_foot: float = 0.5  # kg per equipped foot (calcaneus)

    @property
    def enabled(self) -> bool:
        return bool(self.joints)

    @property
    def legs(self) -> tuple[str, ...]:
        return SIDES if self.side == "both" else (self.side,)

    @property
    def actuators(self) -> tuple[tuple[str, str], ...]:
        """(side, joint) of each exo torque, in the command order: per leg (right first) hip, knee, ankle."""
        return tuple((s, j) for s in self.legs for j in EXO_JOINTS if j in self.joints)

    def peak_torque(self, joint: str) -> float:
        return {"hip": self.peak_torque_hip, "knee": self.peak_torque_knee, "ankle": self.peak_torque_ankle}[joint]

    @classmethod
    def preset(cls, name: str) -> ExoConfig:
        return _preset(EXO_PRESETS, name, "exo")


EXO_PRESETS = {
    "none": ExoConfig(),
    "hip": ExoConfig(name="hip", joints=("hip",)),  # bilateral hip flexion-extension assistance
    "knee": ExoConfig(name="knee", joints=("knee",)),
    "ankle": ExoConfig(name="ankle", joints=("ankle",)),  # bilateral ankle plantar/dorsiflexion
    "ankle_right": ExoConfig(name="ankle_right", joints=("ankle",), side="r"),
    "hip_knee_ankle": ExoConfig(name="hip_knee_ankle", joints=EXO_JOINTS),
}


def exo_enabled(env_config) -> bool:
    """Whether an env config (any env's) puts an exoskeleton on the leg."""
    exo = getattr(env_config, "exo", None)
    return exo is not None and exo.enabled


def _preset(presets: dict, name: str, key: str):
    if name not in presets:
        raise ValueError(f"config key 'env.{key}': unknown preset {name!r}; presets: {', '.join(presets)}")
    return presets[name]


def validate_patient(p: PatientConfig) -> None:
    """ValueError naming the first impossible value of a patient."""
    p.strength_scale(), p.time_constant_scale(), p.delay_steps(), p.spasticity_gains()
    if not (np.isfinite(p.spasticity_threshold) and p.spasticity_threshold >= 0):
        raise ValueError(f"env.patient.spasticity_threshold must be >= 0, got {p.spasticity_threshold}")


def validate_exo(e: ExoConfig) -> None:
    """ValueError naming the first impossible value of an exoskeleton."""
    unknown = [j for j in e.joints if j not in EXO_JOINTS]
    if unknown or len(set(e.joints)) != len(e.joints):
        raise ValueError(f"env.exo.joints must be distinct ones of {', '.join(EXO_JOINTS)}, got {list(e.joints)}")
    if e.side not in EXO_SIDES:
        raise ValueError(f"env.exo.side must be one of {', '.join(EXO_SIDES)}, got {e.side!r}")
    for f in dataclasses.fields(e):
        value = getattr(e, f.name)
        if f.name.startswith(("peak_torque", "torque_rate")) and not value > 0:
            raise ValueError(f"env.exo.{f.name} must be > 0, got {value}")
        if f.name in ("strength_assist_gain", "moment_assist_gain") and not value >= 0:
            raise ValueError(f"env.exo.{f.name} must be >= 0, got {value}")
        if f.name.startswith("mass_") and not value >= 0:
            raise ValueError(f"env.exo.{f.name} must be >= 0 kg, got {value}")

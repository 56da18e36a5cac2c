"""R_g, the paper's gait reward (Li et al. 2023, Eqs. 13-20, as SPEC.md reads them), in JAX.

Per leg and joint (hip flexion, hip adduction, knee, ankle): r = w_F F(q) + w_G G(q), summed with
joint weights, where at the current gait phase q_d is the normative mean angle and sigma its SD:
- F = exp(-d^2 / (2 sigma^2)) / (sigma sqrt(2 pi)), d = |q - q_d| (degrees): maximal at q_d;
- G = -max(0, q - (q_d + sigma)) - max(0, (q_d - sigma) - q): 0 inside the +/-1 SD band, minus
  the excess in degrees outside it.
The penalty part P = sum w_joint w_G G is unbounded below, while F >= 0 is at most ~0.09 per step
(both legs, joint weights 0.125): far from the band P outweighs any per-step alive bonus, so that
living longer costs reward. ``gait_reward(..., g_max=...)`` bounds it (``bounded_penalty``):
P_b = -g_max tanh(-P / g_max), the paper's linear P for small deviations, never below -g_max.
Angles use the clinical signs of the data (flexion, adduction, knee flexion, dorsiflexion +).
The phase of each leg runs from its heel strike (rising edge of vertical GRF, 0 %) over the
duration of that leg's last stride; an open-loop clock is the alternative.

Normative data: ``envs/data/schwartz2008_lower_limb_angles.csv``, from Schwartz MH, Rozumalski A,
Trost JP (2008), "The effect of walking speed on the gait of typically developing children",
J Biomech 41(8):1639-1650, doi:10.1016/j.jbiomech.2008.03.015 (supplementary "Joint Rotations":
mean and SD over the cycle in 2 % steps for five walking-speed groups). The groups are bins of
dimensionless speed v / sqrt(g L_leg); ``walking_speed`` turns a group's mean (the article's ANOVA
sheet) into m/s for a given leg length.
"""

from __future__ import annotations

import csv
import functools
import math
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from envs.l2m2019_config import SPEED_GROUPS

DATA_CSV = Path(__file__).resolve().parent / "data" / "schwartz2008_lower_limb_angles.csv"
JOINTS = ("hip_flexion", "hip_adduction", "knee_flexion", "ankle_dorsiflexion")
# clinical angle (deg) = sign * degrees(OpenSim coordinate)
CLINICAL_SIGN = {"hip_flexion": 1.0, "hip_adduction": 1.0, "knee_flexion": -1.0, "ankle_dorsiflexion": 1.0}
# Schwartz 2008's mean dimensionless walking speed v / sqrt(g L_leg) of each group (ANOVA sheet).
DIMENSIONLESS_SPEED = {"very_slow": 0.17, "slow": 0.29, "free": 0.43, "fast": 0.56, "very_fast": 0.69}
COORDINATE_OF = {"hip_flexion": "hip_flexion", "hip_adduction": "hip_adduction",
                 "knee_flexion": "knee_angle", "ankle_dorsiflexion": "ankle_angle"}  # fmt: skip


class NormativeGait(NamedTuple):
    pct: np.ndarray  # [51] 0, 2, ..., 100
    mean: np.ndarray  # [4, 51] degrees, JOINTS order
    sd: np.ndarray  # [4, 51]


@functools.cache
def load_normative(speed: str = "free", path: str | Path = DATA_CSV) -> NormativeGait:
    """Schwartz 2008 mean and SD curves of one speed group."""
    if speed not in SPEED_GROUPS:
        raise ValueError(f"unknown speed group {speed!r}; one of {', '.join(SPEED_GROUPS)}")
    rows = {}
    with open(path) as f:
        for r in csv.DictReader(f):
            if r["speed"] == speed:
                rows.setdefault(r["joint"], []).append(
                    (float(r["pct_gait_cycle"]), float(r["mean_deg"]), float(r["sd_deg"]))
                )
    pct = np.array([p for p, _, _ in sorted(rows[JOINTS[0]])])
    mean = np.array([[m for _, m, _ in sorted(rows[j])] for j in JOINTS])
    sd = np.array([[s for _, _, s in sorted(rows[j])] for j in JOINTS])
    return NormativeGait(pct, mean, sd)


class PhaseState(NamedTuple):
    time_since_strike: jax.Array  # [2] s, per leg (right, left)
    stride_time: jax.Array  # [2] s, duration of each leg's last stride


def init_phase(default_stride: float) -> PhaseState:
    return PhaseState(jnp.zeros(2, jnp.float32), jnp.full(2, default_stride, jnp.float32))


def update_phase(state: PhaseState, heel_strike: jax.Array, dt: float, min_stride: float = 0.3,
                 max_stride: float = 3.0) -> PhaseState:  # fmt: skip
    """Advance each leg's clock; a heel strike closes the stride (if plausible) and restarts it."""
    t = state.time_since_strike + dt
    plausible = heel_strike & (t >= min_stride) & (t <= max_stride)
    stride = jnp.where(plausible, t, state.stride_time)
    return PhaseState(jnp.where(heel_strike, 0.0, t), stride)


def contact_phase_pct(state: PhaseState) -> jax.Array:
    """[2] gait phase in % per leg from the last heel strike (held at 100 % until the next one)."""
    return 100.0 * jnp.minimum(state.time_since_strike / state.stride_time, 1.0)


def clock_phase_pct(time: jax.Array, period: float) -> jax.Array:
    """[2] open-loop phase: right leg from t = 0, left leg half a cycle later."""
    base = jnp.mod(time / period, 1.0)
    return 100.0 * jnp.stack([base, jnp.mod(base + 0.5, 1.0)])


def walking_speed(speed: str, leg_length: float, gravity: float = 9.80665) -> float:
    """A speed group's mean walking speed in m/s for a leg ``leg_length`` m long."""
    return DIMENSIONLESS_SPEED[speed] * math.sqrt(gravity * leg_length)


def mean_slope(norm: NormativeGait) -> np.ndarray:
    """[4, 51] d(mean)/d(phase) in degrees per % of the cycle: central differences on the curve as a
    periodic one (the 100 % point is taken to be the 0 % one)."""
    cycle = norm.mean[:, :-1]
    slope = (np.roll(cycle, -1, axis=1) - np.roll(cycle, 1, axis=1)) / (2 * (norm.pct[1] - norm.pct[0]))
    return np.concatenate([slope, slope[:, :1]], axis=1)


def interpolate(curves: np.ndarray, pct: np.ndarray, phase_pct: jax.Array) -> jax.Array:
    """[2 legs, n] values of [n, len(pct)] curves at each leg's phase (linear between grid points)."""
    curves = jnp.asarray(curves, jnp.float32)
    x = jnp.clip(phase_pct, 0.0, 100.0) / (pct[1] - pct[0])
    i = jnp.clip(jnp.floor(x).astype(jnp.int32), 0, len(pct) - 2)
    w = (x - i)[:, None]
    return curves[:, i].T * (1 - w) + curves[:, i + 1].T * w


def desired(norm: NormativeGait, phase_pct: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Normative mean and SD [2 legs, 4 joints] at each leg's phase (linear in 2 % bins)."""
    return interpolate(norm.mean, norm.pct, phase_pct), interpolate(norm.sd, norm.pct, phase_pct)


def clinical_angles_deg(qpos: jax.Array, qpos_index: dict[str, int]) -> jax.Array:
    """[2 legs, 4 joints] angles in degrees with the normative data's signs."""
    rows = []
    for side in "rl":
        rows.append(jnp.stack([CLINICAL_SIGN[j] * jnp.degrees(qpos[qpos_index[f"{COORDINATE_OF[j]}_{side}"]])
                               for j in JOINTS]))  # fmt: skip
    return jnp.stack(rows)


def gait_terms(angle, mean, sd):
    """F (Eq. 15, mu = 0, sigma = normative SD) and G (Eqs. 17-20) per leg and joint."""
    d = jnp.abs(angle - mean)
    f = jnp.exp(-(d**2) / (2 * sd**2)) / (sd * jnp.sqrt(2 * jnp.pi))
    g = -jnp.maximum(0.0, angle - (mean + sd)) - jnp.maximum(0.0, (mean - sd) - angle)
    return f, g


def bounded_penalty(penalty, bound: float):
    """A penalty (<= 0) bounded to (-bound, 0]: -bound tanh(-penalty / bound).

    Strictly increasing in ``penalty``, so it ranks states as the unbounded one does; equal to it
    to first order (1.3 % smaller at |penalty| = 0.2 bound, 3 % at 0.3 bound, 24 % at the bound)
    and smooth, where a clip would drop every difference beyond the bound.
    """
    return -bound * jnp.tanh(-penalty / bound)


def squared_deviation_sd(angle, mean, sd, joint_weights) -> jax.Array:
    """The joint-weighted mean over legs and joints of ((q - q_d) / sigma)^2: the squared distance
    from the normative curves in SDs, whose mean over a gait cycle is the squared RMSE (SD) that
    ``atsd3 evaluate`` reports (a joint the model locks adds a constant)."""
    w = jnp.asarray(joint_weights)[None, :]
    return jnp.sum(w * ((angle - mean) / sd) ** 2) / (angle.shape[0] * jnp.sum(w))


def gait_reward(angle, mean, sd, joint_weights, w_f: float, w_g: float, g_max: float | None = None):
    """R_g of one step: sum over legs and joints of w_joint (w_F F + w_G G); also F and G parts.

    With ``g_max`` the G part (summed over legs and joints) is ``bounded_penalty(G part, g_max)``;
    None gives the paper's linear form.
    """
    f, g = gait_terms(angle, mean, sd)
    w = jnp.asarray(joint_weights)[None, :]
    f_part, g_part = jnp.sum(w * w_f * f), jnp.sum(w * w_g * g)
    if g_max is not None:
        g_part = bounded_penalty(g_part, g_max)
    return f_part + g_part, f_part, g_part

"""Gait-cycle analysis of recorded rollouts (NumPy): heel strikes, cycles, the normative comparison.

A cycle of one leg runs from a heel strike (a rising edge of that foot's contact, after at least
``min_swing_s`` off the ground) to its next one. Cycles cut by a fall or by the end of the
recording are incomplete and dropped; so are cycles outside [``min_cycle_s``, ``max_cycle_s``] and
cycles whose duration is more than ``max_relative_deviation`` from the median of the leg's
others (a missed or extra step). Each kept cycle is resampled to 0, 2, ..., 100 % (linear) and
the cycles are averaged.

The comparison with the Schwartz et al. (2008) curves of one speed group follows Li et al. (2023)
Eqs. 21-22: per joint, MAE = mean |y - y'| and RMSE = sqrt(mean (y - y')^2) over the 51 points,
in degrees and in units of the normative SD (the error at each point divided by that point's SD,
the units of the paper's Tables 3-4), plus the fraction of the 51 points inside the +/-1 SD band.
"""

from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from envs.gait_reward import JOINTS, NormativeGait
from envs.patient_config import EXO_JOINTS

PCT = np.arange(0, 101, 2, dtype=np.float64)  # the normative data's grid: 0, 2, ..., 100 % of the cycle
LEGS = ("right", "left")
# The paper's Tables 3-4 column order and labels.
TABLE_JOINTS = ("hip_adduction", "hip_flexion", "knee_flexion", "ankle_dorsiflexion")
JOINT_LABELS = {
    "hip_adduction": "Hip Ad/Abduction",
    "hip_flexion": "Hip Flex/Extension",
    "knee_flexion": "Knee",
    "ankle_dorsiflexion": "Ankle",
}


@dataclass(frozen=True)
class SegmentationConfig:
    """Which contacts count as heel strikes and which cycles are kept."""

    min_swing_s: float = 0.05  # the foot must have been off the ground this long before a heel strike
    min_cycle_s: float = 0.4  # shorter cycles are dropped (a stumble or contact chatter)
    max_cycle_s: float = 2.5  # longer ones too (a stand-still or a missed strike)
    max_relative_deviation: float = 0.3  # drop a cycle this far (fraction) from the median duration


@dataclass
class Cycle:
    episode: int
    leg: int  # 0 right, 1 left
    start: int  # sample index of the heel strike (0 %)
    end: int  # sample index of the next heel strike (100 %)
    duration_s: float
    stance_fraction: float  # fraction of the cycle with the foot in contact


@dataclass
class Segmentation:
    cycles: list[Cycle] = field(default_factory=list)
    dropped: dict[str, int] = field(default_factory=lambda: {"incomplete": 0, "duration": 0, "irregular": 0})
    heel_strikes: list[np.ndarray] = field(default_factory=list)  # per (episode, leg): strike indices


def heel_strikes(contact: np.ndarray, dt: float, min_swing_s: float = 0.05) -> np.ndarray:
    """Indices where ``contact`` [T] rises after at least ``min_swing_s`` without contact."""
    contact = np.asarray(contact, bool)
    rises = np.flatnonzero(contact[1:] & ~contact[:-1]) + 1
    if len(rises) == 0:
        return rises
    min_off = max(1, round(min_swing_s / dt))
    off_start = np.flatnonzero(~contact[1:] & contact[:-1]) + 1  # first sample of each swing
    keep = []
    for r in rises:
        began = off_start[off_start < r]
        if len(began) and r - began[-1] >= min_off:
            keep.append(r)
    return np.asarray(keep, dtype=np.int64)


def segment(contact: np.ndarray, alive: np.ndarray, dt: float, cfg: SegmentationConfig | None = None) -> Segmentation:
    """Gait cycles of every episode and leg: contact [T, B, 2], alive [T, B] (False after a fall)."""
    cfg = cfg or SegmentationConfig()
    contact, alive = np.asarray(contact, bool), np.asarray(alive, bool)
    out = Segmentation()
    per_leg: list[list[Cycle]] = [[], []]
    for b in range(contact.shape[1]):
        n_alive = int(np.argmin(alive[:, b])) if not alive[:, b].all() else alive.shape[0]
        for leg in range(2):
            c = contact[:n_alive, b, leg]
            strikes = heel_strikes(c, dt, cfg.min_swing_s)
            out.heel_strikes.append(strikes)
            if n_alive:  # the part before the first strike and the part after the last
                out.dropped["incomplete"] += 2 if len(strikes) else 1
            for s, e in itertools.pairwise(strikes):
                duration = (e - s) * dt
                if not cfg.min_cycle_s <= duration <= cfg.max_cycle_s:
                    out.dropped["duration"] += 1
                    continue
                per_leg[leg].append(Cycle(b, leg, int(s), int(e), float(duration), float(c[s:e].mean())))
    for cycles in per_leg:  # against the median of the leg's cycles over all episodes
        if len(cycles) >= 3:
            median = np.median([cy.duration_s for cy in cycles])
            regular = [abs(cy.duration_s - median) <= cfg.max_relative_deviation * median for cy in cycles]
            out.dropped["irregular"] += regular.count(False)
            cycles = [cy for cy, ok in zip(cycles, regular, strict=True) if ok]
        out.cycles.extend(cycles)
    return out


def resample(x: np.ndarray, start: int, end: int, pct: np.ndarray = PCT) -> np.ndarray:
    """x[start..end] (inclusive, first axis) on ``pct`` % of the cycle, linearly; [len(pct), ...]."""
    x = np.asarray(x, np.float64)
    t = np.arange(end - start + 1, dtype=np.float64)
    where = pct / 100.0 * (end - start)
    flat = x[start : end + 1].reshape(end - start + 1, -1)
    cols = [np.interp(where, t, flat[:, k]) for k in range(flat.shape[1])]
    return np.stack(cols, axis=-1).reshape((len(pct), *x.shape[1:]))


def cycle_curves(series: np.ndarray, cycles: list[Cycle]) -> np.ndarray:
    """series [T, B, 2 legs, ...] -> every cycle resampled: [n_cycles, 51, ...] (its own leg)."""
    if not cycles:
        return np.zeros((0, len(PCT), *series.shape[3:]))
    return np.stack([resample(series[:, c.episode, c.leg], c.start, c.end) for c in cycles])


def compare(simulated: np.ndarray, mean: np.ndarray, sd: np.ndarray) -> dict[str, float]:
    """Eqs. 21-22 of one curve [51] against the normative mean and SD [51]."""
    err = np.asarray(simulated, np.float64) - mean
    z = err / sd
    return {
        "rmse_deg": float(np.sqrt(np.mean(err**2))),
        "mae_deg": float(np.mean(np.abs(err))),
        "rmse_sd": float(np.sqrt(np.mean(z**2))),
        "mae_sd": float(np.mean(np.abs(z))),
        "within_1sd": float(np.mean(np.abs(z) <= 1.0)),
    }


def joint_metrics(curves: np.ndarray, norm: NormativeGait) -> dict[str, Any]:
    """Mean and SD over cycles [51, 4] and the comparison per joint, for cycles [n, 51, 4]."""
    if len(curves) == 0:
        return {"cycles": 0, "mean": None, "sd": None, "metrics": None}
    mean = curves.mean(axis=0)
    sd = curves.std(axis=0)
    metrics = {j: compare(mean[:, k], norm.mean[k], norm.sd[k]) for k, j in enumerate(JOINTS)}
    return {"cycles": len(curves), "mean": mean, "sd": sd, "metrics": metrics}


def legs_mean_metrics(right: dict[str, Any] | None, left: dict[str, Any] | None) -> dict[str, Any] | None:
    """Per joint, the mean of the two legs' own figures (each leg's mean cycle against the curve);
    None unless both legs have cycles. Unlike the pooled "both" (the mean cycle of both legs'
    cycles together), two legs that err in opposite directions do not cancel here: an asymmetric
    gait scores no better than its legs."""
    if right is None or left is None:
        return None
    return {j: {k: None if right[j][k] is None or left[j][k] is None else 0.5 * (right[j][k] + left[j][k])
                for k in right[j]} for j in right}  # fmt: skip


def moved_joints(model: str) -> tuple[str, ...]:
    """The ``TABLE_JOINTS`` a leg model moves: all four, or without hip adduction on ``planar``
    (locked at 0 there, its error is a constant no policy changes)."""
    return tuple(j for j in TABLE_JOINTS if not (model == "planar" and j == "hip_adduction"))


def cycle_rmse_sd(angles: np.ndarray, contact: np.ndarray, alive: np.ndarray, dt: float, norm: NormativeGait,
                  joints: tuple[str, ...] = TABLE_JOINTS) -> float:  # fmt: skip
    """The mean over ``joints`` of the RMSE (SD) of the mean gait cycle of both legs against ``norm``,
    what ``atsd3 evaluate`` reports per joint, from angles [T, B, 2, 4], contact [T, B, 2] and alive
    [T, B]; NaN when the recording holds no complete cycle."""
    seg = segment(contact, alive, dt)
    result = joint_metrics(cycle_curves(np.asarray(angles, np.float64), seg.cycles), norm)
    if result["metrics"] is None:
        return float("nan")
    return float(np.mean([result["metrics"][j]["rmse_sd"] for j in joints]))


@dataclass
class GaitAnalysis:
    """Everything ``analyse`` finds in a recording (see ``to_json``)."""

    speed_group: str
    dt: float
    segmentation: Segmentation
    legs: dict[str, dict[str, Any]]  # right, left, both: cycles, mean/sd [51, 4], metrics per joint
    activation: dict[str, np.ndarray | None]  # right, left: mean activation over the cycle [51, 11]
    basics: dict[str, Any]
    norm: NormativeGait
    # right, left: mean exoskeleton torque (N m) and power (W) over the cycle, [51, 3] (hip, knee,
    # ankle); None without an exoskeleton in the recording
    exo: dict[str, dict[str, np.ndarray | None]] | None = None

    def to_json(self) -> dict[str, Any]:
        def curves(x):
            return None if x is None else {j: np.round(x[:, k], 4).tolist() for k, j in enumerate(JOINTS)}

        return {
            "speed_group": self.speed_group,
            "dt": self.dt,
            "cycles": {leg: self.legs[leg]["cycles"] for leg in self.legs},
            "dropped_cycles": self.segmentation.dropped,
            "metrics": {leg: self.legs[leg]["metrics"] for leg in self.legs},
            "metrics_legs_mean": legs_mean_metrics(self.legs["right"]["metrics"], self.legs["left"]["metrics"]),
            "mean_cycle_deg": {leg: curves(self.legs[leg]["mean"]) for leg in self.legs},
            "sd_cycle_deg": {leg: curves(self.legs[leg]["sd"]) for leg in self.legs},
            "activation_cycle": {
                leg: None if a is None else np.round(a, 4).tolist() for leg, a in self.activation.items()
            },
            "basics": self.basics,
            "exo_cycle": self._exo_json(),
            "pct_gait_cycle": PCT.tolist(),
            "cycle_list": [asdict(c) for c in self.segmentation.cycles],
        }

    def _exo_json(self) -> dict[str, Any] | None:
        if self.exo is None:
            return None

        def joints(x):
            return None if x is None else {j: np.round(x[:, k], 3).tolist() for k, j in enumerate(EXO_JOINTS)}

        return {kind: {leg: joints(x) for leg, x in legs.items()} for kind, legs in self.exo.items()}


def analyse(record: dict[str, np.ndarray], dt: float, norm: NormativeGait, speed_group: str,
            cfg: SegmentationConfig | None = None) -> GaitAnalysis:  # fmt: skip
    """Gait cycles, joint metrics and gait basics of a rollout recorded by ``atsd3_jax.analysis.evaluation``.

    ``record`` holds [T, B, ...] arrays: angles [.., 2, 4], contact [.., 2], alive, activation
    [.., 22], pelvis_xy, pelvis_velocity, target_velocity [.., 2], heel_xy [.., 2, 2].
    """
    alive = np.asarray(record["alive"], bool)
    seg = segment(record["contact"], alive, dt, cfg)
    angles = np.asarray(record["angles"], np.float64)
    legs: dict[str, dict[str, Any]] = {}
    per_leg = [[c for c in seg.cycles if c.leg == k] for k in range(2)]
    for k, name in enumerate(LEGS):
        legs[name] = joint_metrics(cycle_curves(angles, per_leg[k]), norm)
    legs["both"] = joint_metrics(cycle_curves(angles, seg.cycles), norm)
    act = np.asarray(record["activation"], np.float64)
    act = act.reshape(*act.shape[:2], 2, act.shape[-1] // 2)  # [T, B, 2 legs, 11]
    activation = {}
    for k, name in enumerate(LEGS):
        c = cycle_curves(act, per_leg[k])
        activation[name] = c.mean(axis=0) if len(c) else None
    exo = None
    if "exo_torque" in record and np.any(np.asarray(record["exo_torque"]) != 0):
        exo = {}
        for kind in ("torque", "power"):
            series = np.asarray(record[f"exo_{kind}"], np.float64)  # [T, B, 2 legs, 3 joints]
            curves = [cycle_curves(series, per_leg[k]) for k in range(2)]
            exo[kind] = {name: c.mean(axis=0) if len(c) else None for name, c in zip(LEGS, curves, strict=True)}
    return GaitAnalysis(speed_group, dt, seg, legs, activation, gait_basics(record, seg, dt), norm, exo)


def symmetry_index(right: float | None, left: float | None) -> float | None:
    """Robinson et al. 1987's symmetry index, |R - L| / ((R + L) / 2), as a fraction (0: symmetric)."""
    if right is None or left is None or right + left <= 0:
        return None
    return float(abs(right - left) / (0.5 * (right + left)))


def _mean(values) -> float | None:
    values = [float(v) for v in values]
    return float(np.mean(values)) if values else None


def while_alive(x: np.ndarray, alive: np.ndarray) -> np.ndarray:
    """``x`` [T, B, ...] as float64, 0 after each episode's end: what a fallen leg's simulation gives
    after its fall (NaN where it diverged) counts for nothing in the sums over alive steps."""
    mask = np.asarray(alive, bool).reshape(alive.shape + (1,) * (np.ndim(x) - 2))
    return np.where(mask, np.asarray(x, np.float64), 0.0)


def gait_basics(record: dict[str, np.ndarray], seg: Segmentation, dt: float) -> dict[str, Any]:
    """Walking speed vs target, step and stride length, cadence, stance fraction, survival, falls."""
    alive = np.asarray(record["alive"], bool)
    steps, episodes = alive.shape
    survived = alive.sum(axis=0)  # samples alive per episode
    v = while_alive(record["pelvis_velocity"], alive)
    v_tgt = while_alive(record["target_velocity"], alive)
    speed = np.linalg.norm(v, axis=-1)
    target_speed = np.linalg.norm(v_tgt, axis=-1)
    error = np.linalg.norm(v - v_tgt, axis=-1)
    n = max(int(alive.sum()), 1)
    heels = np.asarray(record["heel_xy"], np.float64)
    step_lengths: list[list[float]] = [[], []]  # distance between the heels at each heel strike, per striking leg
    for i, strikes in enumerate(seg.heel_strikes):
        b = i // 2
        for s in strikes:
            step_lengths[i % 2].append(np.linalg.norm(heels[s, b, 0] - heels[s, b, 1]))
    step_right, step_left = _mean(step_lengths[0]), _mean(step_lengths[1])
    pelvis = np.asarray(record["pelvis_xy"], np.float64)
    last = np.maximum(survived - 1, 0)  # each episode's last alive sample
    travel = np.array([np.linalg.norm(pelvis[t, b] - pelvis[0, b]) for b, t in enumerate(last)])
    strides = [np.linalg.norm(pelvis[c.end, c.episode] - pelvis[c.start, c.episode]) for c in seg.cycles]
    durations = [c.duration_s for c in seg.cycles]
    stride_time = _mean(durations)
    all_strikes = sum(len(s) for s in seg.heel_strikes)
    return {
        "episodes": episodes,
        "recorded_s": steps * dt,
        "survival_s_mean": float(survived.mean() * dt),
        "survival_s_min": float(survived.min() * dt),
        "falls": int((survived < steps).sum()),
        "distance_m_mean": float(travel.mean()),  # the pelvis's travel up to the fall or the end
        "walking_speed_mps": float((speed * alive).sum() / n),
        "target_speed_mps": float((target_speed * alive).sum() / n),
        "speed_ratio": float((speed * alive).sum() / max((target_speed * alive).sum(), 1e-9)),
        "velocity_error_mps": float((error * alive).sum() / n),
        "forward_speed_mps": float(
            ((v * v_tgt).sum(-1) / np.maximum(target_speed, 1e-9) * alive).sum() / n
        ),  # along the target direction
        "heel_strikes": all_strikes,
        "heel_strikes_per_min": float(all_strikes / max(survived.sum() * dt, 1e-9) * 60.0),
        "gait_cycles": len(seg.cycles),
        "stride_time_s": stride_time,
        "cadence_steps_per_min": None if stride_time is None else 120.0 / stride_time,
        "stride_length_m": _mean(strides),
        "step_length_m": _mean(step_lengths[0] + step_lengths[1]),
        "step_length_right_m": step_right,
        "step_length_left_m": step_left,
        "step_length_symmetry_index": symmetry_index(step_right, step_left),
        "stance_fraction": _mean(c.stance_fraction for c in seg.cycles),
        **_effort_basics(record, alive, float(travel.sum()), dt),
    }


def _effort_basics(record: dict[str, np.ndarray], alive: np.ndarray, distance: float, dt: float) -> dict[str, Any]:
    """The metabolic proxy (mean per alive step, and summed per metre walked) and the exoskeleton's
    mean |torque| and mean positive power (W) per actuated joint, where the recording has them."""
    out: dict[str, Any] = {}
    n = max(int(alive.sum()), 1)
    if "metabolic" in record:
        metabolic = while_alive(record["metabolic"], alive)
        out["metabolic_proxy"] = float((metabolic * alive).sum() / n)
        out["metabolic_proxy_per_m"] = float((metabolic * alive).sum() * dt / distance) if distance > 0 else None
    if "exo_torque" in record:
        torque = while_alive(record["exo_torque"], alive)
        power = while_alive(record["exo_power"], alive)
        mask = alive[..., None, None]
        abs_torque = (np.abs(torque) * mask).sum(axis=(0, 1)) / n  # [2 legs, 3 joints]
        positive = (np.maximum(power, 0) * mask).sum(axis=(0, 1)) / n
        out["exo_torque_abs_mean_nm"] = {f"{j}_{side}": float(abs_torque[k, i])
                                         for k, side in enumerate("rl") for i, j in enumerate(EXO_JOINTS)
                                         if np.any(torque[:, :, k, i] != 0)}  # fmt: skip
        out["exo_positive_power_w"] = {key: float(positive["rl".index(key[-1]), EXO_JOINTS.index(key[:-2])])
                                       for key in out["exo_torque_abs_mean_nm"]}  # fmt: skip
    return out


# the rows of the paper's Tables 3-4: (label, metric key, format, which is better)
TABLE_METRICS = (("RMSE (SD)", "rmse_sd", "{:.2f}", "min"), ("MAE (SD)", "mae_sd", "{:.2f}", "min"),
                 ("RMSE (deg)", "rmse_deg", "{:.1f}", "min"), ("MAE (deg)", "mae_deg", "{:.1f}", "min"),
                 ("within 1 SD (%)", "within_1sd", "{:.0%}", "max"))  # fmt: skip
TABLE_LEGS = (("right", "right leg"), ("left", "left leg"), ("both", "mean (both legs' cycles)"),
              ("legs_mean", "mean of the two legs' figures"))  # fmt: skip


def table_rows(analysis: GaitAnalysis | dict[str, Any]) -> list[dict[str, Any]]:
    """The joint metrics as rows (per leg, pooled, then the legs' mean; one row per metric of ``TABLE_METRICS``):
    ``leg``, ``leg_title``, ``cycles``, ``metric``, ``key``, ``better`` ("min"/"max"), ``format`` and
    ``values`` {joint: value or None}, joints in ``TABLE_JOINTS`` order. Text, HTML and CSV use them."""
    data = analysis.to_json() if isinstance(analysis, GaitAnalysis) else analysis
    by_leg = {**data["metrics"], "legs_mean": legs_mean_metrics(data["metrics"]["right"], data["metrics"]["left"])}
    cycles = {**data["cycles"], "legs_mean": data["cycles"]["right"] + data["cycles"]["left"]}
    rows = []
    for leg, title in TABLE_LEGS:
        metrics = by_leg[leg]
        for label, key, fmt, better in TABLE_METRICS:
            values = {j: None if metrics is None or metrics[j][key] is None else float(metrics[j][key])
                      for j in TABLE_JOINTS}  # fmt: skip
            rows.append({"leg": leg, "leg_title": title, "cycles": cycles[leg], "metric": label,
                         "key": key, "better": better, "format": fmt, "values": values})  # fmt: skip
    return rows


def format_table(analysis: GaitAnalysis | dict[str, Any]) -> str:
    """The joint metrics in the layout of the paper's Tables 3-4 (one block per leg), then the basics."""
    data = analysis.to_json() if isinstance(analysis, GaitAnalysis) else analysis
    width = 20
    header = "".ljust(18) + "".join(JOINT_LABELS[j].rjust(width) for j in TABLE_JOINTS)
    lines = [f"normative curves: Schwartz et al. 2008, {data['speed_group']} speed group"]
    dropped = ", ".join(f"{v} {k}" for k, v in data["dropped_cycles"].items())
    kept = data["cycles"]
    lines.append(f"gait cycles kept: right {kept['right']}, left {kept['left']} (dropped: {dropped})")
    for row in table_rows(data):
        if row["key"] == TABLE_METRICS[0][1]:
            lines += ["", f"{row['leg_title']}: {row['cycles']} cycles", header]
        cells = ["-" if v is None else row["format"].format(v).rstrip("%") for v in row["values"].values()]
        lines.append(row["metric"].ljust(18) + "".join(c.rjust(width) for c in cells))
    b = data["basics"]

    def num(x, fmt):
        return "-" if x is None else fmt.format(x)

    lines += [
        "",
        f"episodes {b['episodes']} x {b['recorded_s']:.1f} s: survival {b['survival_s_mean']:.2f} s mean "
        f"({b['survival_s_min']:.2f} s min), {b['falls']} fall(s)",
        f"walking speed {b['walking_speed_mps']:.2f} m/s vs target {b['target_speed_mps']:.2f} m/s "
        f"(ratio {b['speed_ratio']:.2f}; |v - v_tgt| {b['velocity_error_mps']:.2f} m/s)",
        f"cadence {num(b['cadence_steps_per_min'], '{:.0f}')} steps/min, stride {num(b['stride_time_s'], '{:.2f}')} s"
        f" / {num(b['stride_length_m'], '{:.2f}')} m, step length {num(b['step_length_m'], '{:.2f}')} m, "
        f"stance {num(b['stance_fraction'], '{:.0%}')} of the cycle",
        f"step length right {num(b.get('step_length_right_m'), '{:.2f}')} m, left "
        f"{num(b.get('step_length_left_m'), '{:.2f}')} m: symmetry index "
        f"{num(b.get('step_length_symmetry_index'), '{:.1%}')}",
    ]
    if b.get("metabolic_proxy") is not None:
        lines.append(f"metabolic proxy {b['metabolic_proxy']:.4f} per step, "
                     f"{num(b.get('metabolic_proxy_per_m'), '{:.4f}')} per m walked")  # fmt: skip
    if b.get("exo_torque_abs_mean_nm"):
        lines.append("exoskeleton: " + ", ".join(
            f"{k} |torque| {v:.1f} N m, positive power {b['exo_positive_power_w'][k]:.1f} W"
            for k, v in b["exo_torque_abs_mean_nm"].items()))  # fmt: skip
    return "\n".join(lines)

"""The paper's figures with matplotlib (Agg), each written as PNG and SVG.

- ``learning_curves``: Fig. 8, return vs episodes / env steps / wall time, mean over seeds +/- SD.
- ``joint_cycles``: Figs. 9-10, per joint the simulated mean cycle +/- SD against the normative
  mean and its +/-1 SD band; ``joint_cycles_compared`` draws several gaits on the same panels.
- ``muscle_patterns``: mean activation of the 11 muscles over the gait cycle, per leg.
- ``reward_terms``: each reward term (mean per step) over training.
- ``es_curves``: a CMA-ES run's fitness, survival and step size per generation.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from atsd3_jax.analysis import gait
from envs.gait_reward import JOINTS

FORMATS = ("png", "svg")
X_LABELS = {"episodes": "episodes (per seed)", "env_steps": "env steps (per seed)", "wall_s": "wall time (min)"}
# Figs. 9-10 panel order: ankle, knee, hip ad/abduction, hip flexion/extension.
FIGURE_JOINTS = ("ankle_dorsiflexion", "knee_flexion", "hip_adduction", "hip_flexion")
MUSCLES = ("HAB", "HAD", "HFL", "GLU", "HAM", "RF", "VAS", "BFSH", "GAS", "SOL", "TA")


@dataclass
class Curve:
    """One seed's curve: x values per axis (episodes, env_steps, wall_s) and the return at each."""

    label: str
    x: dict[str, np.ndarray]
    y: np.ndarray


def save(fig, out_stem: str | Path) -> list[Path]:
    """Write ``fig`` as ``<out_stem>.png`` and ``.svg``; returns the paths."""
    out_stem = Path(out_stem)
    out_stem.parent.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in FORMATS:
        path = out_stem.with_suffix(f".{fmt}")
        fig.savefig(path, dpi=120, bbox_inches="tight")
        paths.append(path)
    plt.close(fig)
    return paths


def smooth(y: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average over ``window`` finite points (NaNs stay out of the mean)."""
    if window <= 1:
        return y
    out = np.full_like(y, np.nan)
    for i in range(len(y)):
        part = y[max(0, i - window + 1) : i + 1]
        part = part[np.isfinite(part)]
        if len(part) and np.isfinite(y[i]):
            out[i] = part.mean()
    return out


def band(curves: list[Curve], axis: str, points: int = 200) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and SD over seeds on a common grid over the range all seeds cover (linear interpolation)."""
    series = []
    for c in curves:
        ok = np.isfinite(c.y)
        series.append((np.asarray(c.x[axis], np.float64)[ok], c.y[ok]))
    series = [(x, y) for x, y in series if len(x) >= 1]
    if not series:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    lo, hi = max(x[0] for x, _ in series), min(x[-1] for x, _ in series)
    grid = np.linspace(lo, hi, points) if hi > lo else np.array([hi])
    ys = np.stack([np.interp(grid, x, y) for x, y in series])
    return grid, ys.mean(axis=0), ys.std(axis=0)


def learning_curves(groups: dict[str, list[Curve]], axis: str, out_stem: str | Path, title: str = "",
                    ylabel: str = "average episode return") -> list[Path]:  # fmt: skip
    """Fig. 8: per group the mean over its seeds with a +/-SD band, against ``axis``."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, curves in groups.items():
        grid, mean, sd = band(curves, axis)
        if len(grid) == 0:
            continue
        x = grid / 60.0 if axis == "wall_s" else grid
        (line,) = ax.plot(x, mean, label=f"{label} ({len(curves)} seed{'s' if len(curves) > 1 else ''})")
        ax.fill_between(x, mean - sd, mean + sd, color=line.get_color(), alpha=0.2, linewidth=0)
    ax.set_xlabel(X_LABELS[axis])
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return save(fig, out_stem)


def _joint_panels(speed_group: str):
    """Figs. 9-10's four panels, each with the normative mean and its +/-1 SD band: (fig, axes in
    ``FIGURE_JOINTS`` order)."""
    from envs.gait_reward import load_normative

    norm = load_normative(speed_group)
    fig, axes = plt.subplots(2, 2, figsize=(9, 6.5), sharex=True)
    for ax, joint in zip(axes.ravel(), FIGURE_JOINTS, strict=True):
        k = JOINTS.index(joint)
        ax.fill_between(norm.pct, norm.mean[k] - norm.sd[k], norm.mean[k] + norm.sd[k], color="tab:red", alpha=0.15,
                        linewidth=0, label="desired +/-1 SD")  # fmt: skip
        ax.plot(norm.pct, norm.mean[k], color="tab:red", label=f"desired ({speed_group})")
        ax.set_title(gait.JOINT_LABELS[joint])
        ax.set_ylabel("degrees")
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("gait cycle (%)")
    return fig, axes.ravel()


def _mean_cycle(ax, analysis: dict[str, Any], leg: str, joint: str, color: str, label: str) -> None:
    """One leg's (or ``both``) mean cycle of one joint +/- its SD over cycles."""
    pct = np.asarray(analysis["pct_gait_cycle"])
    m, s = np.asarray(analysis["mean_cycle_deg"][leg][joint]), np.asarray(analysis["sd_cycle_deg"][leg][joint])
    ax.plot(pct, m, color=color, label=f"{label} ({analysis['cycles'][leg]} cycles)")
    ax.fill_between(pct, m - s, m + s, color=color, alpha=0.15, linewidth=0)


def joint_cycles(
    analysis: dict[str, Any], out_stem: str | Path, legs: tuple[str, ...] = ("right", "left")
) -> list[Path]:
    """Figs. 9-10: per joint, the simulated mean cycle (+/- SD over cycles) of each leg against the
    normative mean and its +/-1 SD band. ``analysis``: ``GaitAnalysis.to_json()``."""
    fig, axes = _joint_panels(analysis["speed_group"])
    for ax, joint in zip(axes, FIGURE_JOINTS, strict=True):
        for leg, color in zip(legs, ("tab:blue", "tab:green"), strict=False):
            if analysis["mean_cycle_deg"][leg] is not None:
                _mean_cycle(ax, analysis, leg, joint, color, f"simulated, {leg}")
    axes[0].legend(fontsize=7)
    if all(analysis["mean_cycle_deg"][leg] is None for leg in legs):
        fig.suptitle("no complete gait cycle in the rollout: desired curves only", fontsize=10)
    return save(fig, out_stem)


def joint_cycles_compared(analyses: dict[str, dict[str, Any]], out_stem: str | Path) -> list[Path]:
    """Figs. 9-10 for several gaits on the same panels (a walker and its adjusted gait): each
    analysis's mean cycle over both legs' cycles (+/- SD), by label, against the normative band of
    the first one's speed group."""
    colors = ("tab:blue", "tab:green", "tab:purple", "tab:orange")
    if not 1 <= len(analyses) <= len(colors):
        raise ValueError(f"joint_cycles_compared draws 1 to {len(colors)} gaits, got {len(analyses)}")
    first = next(iter(analyses.values()))
    fig, axes = _joint_panels(first["speed_group"])
    for ax, joint in zip(axes, FIGURE_JOINTS, strict=True):
        for (label, analysis), color in zip(analyses.items(), colors, strict=False):
            if analysis["mean_cycle_deg"]["both"] is not None:
                _mean_cycle(ax, analysis, "both", joint, color, label)
    axes[0].legend(fontsize=7)
    return save(fig, out_stem)


def muscle_patterns(analysis: dict[str, Any], out_stem: str | Path) -> list[Path]:
    """Mean activation of each muscle over the gait cycle, right and left leg."""
    pct = np.asarray(analysis["pct_gait_cycle"])
    fig, axes = plt.subplots(3, 4, figsize=(11, 7), sharex=True, sharey=True)
    for i, ax in enumerate(axes.ravel()):
        if i >= len(MUSCLES):
            ax.axis("off")
            continue
        for leg, color in (("right", "tab:blue"), ("left", "tab:green")):
            act = analysis["activation_cycle"][leg]
            if act is not None:
                ax.plot(pct, np.asarray(act)[:, i], color=color, label=leg)
        ax.set_title(MUSCLES[i], fontsize=9)
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
    if any(analysis["activation_cycle"][leg] is not None for leg in ("right", "left")):
        axes[0, 0].legend(fontsize=7)
    else:
        fig.text(0.5, 0.5, "no complete gait cycle in the rollout", ha="center", fontsize=12)
    for ax in axes[-1]:
        ax.set_xlabel("gait cycle (%)")
    fig.suptitle("muscle activation over the gait cycle")
    return save(fig, out_stem)


def exo_profiles(analysis: dict[str, Any], out_stem: str | Path) -> list[Path]:
    """The exoskeleton's mean torque and power over the gait cycle, per actuated joint and leg."""
    pct = np.asarray(analysis["pct_gait_cycle"])
    exo = analysis.get("exo_cycle") or {}
    torque = exo.get("torque", {})
    joints = [j for j in ("hip", "knee", "ankle") if any(torque.get(leg) and np.any(torque[leg][j]) for leg in torque)]
    fig, axes = plt.subplots(2, max(len(joints), 1), figsize=(4 * max(len(joints), 1), 6), sharex=True, squeeze=False)
    for col, joint in enumerate(joints):
        for row, (kind, unit) in enumerate((("torque", "N m"), ("power", "W"))):
            ax = axes[row, col]
            for leg, color in (("right", "tab:blue"), ("left", "tab:green")):
                curve = exo[kind].get(leg)
                if curve is not None and np.any(curve[joint]):
                    ax.plot(pct, curve[joint], color=color, label=leg)
            ax.axhline(0, color="0.5", lw=0.8)
            ax.set_title(f"{joint} {kind}", fontsize=10)
            ax.set_ylabel(unit)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
    if not joints:
        fig.text(0.5, 0.5, "no exoskeleton torque over a complete gait cycle", ha="center", fontsize=12)
    for ax in axes[-1]:
        ax.set_xlabel("gait cycle (%)")
    fig.suptitle("exoskeleton torque (+ flexion / dorsiflexion) and power (+ work on the leg)")
    return save(fig, out_stem)


def reward_terms(records: list[dict[str, Any]], out_stem: str | Path) -> list[Path]:
    """Each ``reward/<term>`` (mean per step over a chunk) against env steps."""
    terms = sorted({k for r in records for k in r if k.startswith("reward/")})
    fig, ax = plt.subplots(figsize=(7, 4.5))
    steps = np.array([r["env_steps"] for r in records], np.float64)
    for term in terms:
        y = np.array([np.nan if r.get(term) is None else r[term] for r in records], np.float64)
        if np.nanmax(np.abs(y), initial=0.0) > 0:
            ax.plot(steps, y, label=term.removeprefix("reward/"))
    ax.set_xlabel("env steps (per seed)")
    ax.set_ylabel("reward per step (chunk mean)")
    ax.set_title("reward terms over training")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return save(fig, out_stem)


DIAGNOSTIC_PANELS = (
    ("critics' value against the measured return (evaluation)",
     (("eval/q_first", "Q of the first state and action"), ("eval/discounted_return", "discounted return measured"))),
    ("gradient norms (chunk mean)", (("learner/critic_grad_norm", "critic"), ("learner/actor_grad_norm", "actor"))),
    ("the actor's action change per update (RMS)", (("learner/actor_step", "actor step"),)),
    ("inputs: observation statistics and the actor's features (RMS)",
     (("obs_stats/mean_rms", "obs mean"), ("obs_stats/std_rms", "obs std"),
      ("learner/actor_input_rms", "actor input"))),
    ("residual size (mean |correction|)", (("residual/abs_mean", "residual"),)),
)  # fmt: skip


def learner_diagnostics(records: list[dict[str, Any]], out_stem: str | Path) -> list[Path] | None:
    """What moves as an SD3-family run trains, per chunk: the critics' over-estimation (their Q of
    the evaluation episodes' first states against the discounted returns measured there), the
    gradient norms, the actor's step per update, the input statistics and the residual's size;
    the panels whose metrics the run logged (None if none)."""
    panels = [(title, [(k, label) for k, label in series if any(r.get(k) is not None for r in records)])
              for title, series in DIAGNOSTIC_PANELS]  # fmt: skip
    panels = [(title, series) for title, series in panels if series]
    if not panels:
        return None
    fig, axes = plt.subplots(len(panels), 1, figsize=(7, 2.4 * len(panels)), sharex=True, squeeze=False)
    for ax, (title, series) in zip(axes[:, 0], panels, strict=True):
        for key, label in series:
            rows = [(r["env_steps"], r[key]) for r in records if r.get(key) is not None]
            ax.plot(*np.array(rows, np.float64).T, marker="." if len(rows) < 40 else None, label=label)
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel("env steps (per seed)")
    fig.tight_layout()
    return save(fig, out_stem)


def es_curves(records: list[dict[str, Any]], out_stem: str | Path) -> list[Path]:
    """A CMA-ES run (``atsd3_jax.agents.cmaes.es``) per generation: best, mean and best-so-far fitness; survival
    and the share of episodes that walked the whole episode; CMA-ES's step size."""
    gen = np.array([r["generation"] for r in records])
    fig, (top, mid, low) = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    for key, label in (("fitness_best_so_far", "best so far"), ("fitness_best", "best of generation"),
                       ("fitness_mean", "population mean")):  # fmt: skip
        top.plot(gen, [r[key] for r in records], label=label)
    top.set_ylabel("fitness")
    top.legend(fontsize=8)
    mid.plot(gen, [r["survival"] for r in records], label="survival (fraction of the episode)")
    mid.plot(gen, [r["walked_full"] for r in records], label="episodes walked to the end")
    mid.set_ylim(0, 1.05)
    mid.legend(fontsize=8)
    low.semilogy(gen, [r["sigma"] for r in records])
    low.set_ylabel("CMA-ES sigma")
    low.set_xlabel("generation")
    for ax in (top, mid, low):
        ax.grid(alpha=0.3)
    fig.suptitle("CMA-ES over the reflex controller")
    return save(fig, out_stem)

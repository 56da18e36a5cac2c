"""Learning curves of several runs side by side (the paper's Fig. 8) and their summary numbers.

Runs are grouped by label (default: the run's algorithm variant, e.g. ``AT_SD3``), so the seeds
of one group may come from one multi-seed run (``train.num_seeds``) and from separate runs. The
training curve of a seed is its chunk-mean return of the episodes that ended in each chunk,
against the run's episodes per seed, env steps per seed and wall time. The evaluation curve is
the deterministic evaluation's return (``train.eval_every_chunks``; for PPO, brax's evaluations,
which are also PPO's only return: brax reports no training episodes).

``compare_gait`` sets the evaluated gaits of several runs side by side (``atsd3 compare-gait``): an
assisted patient against the unassisted one and the healthy leg, say. Each run needs its
``eval/gait_metrics.json`` (``atsd3 evaluate``); the first run is the reference of the ratios.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from atsd3_jax.analysis import figures
from atsd3_jax.analysis.figures import Curve
from atsd3_jax.analysis.records import write_json
from atsd3_jax.training.run_dir import RunDir

LAST_POINTS = 5  # the final training return: mean of a seed's last this many chunk means


def _values(records: list[dict[str, Any]], key: str, seed: int) -> np.ndarray:
    out = []
    for r in records:
        per_seed = r.get(f"{key}_per_seed")
        value = per_seed[seed] if per_seed is not None else r.get(key)
        if r.get(key) is None:  # no episode ended in the chunk (older runs wrote 0 per seed then)
            value = None
        out.append(np.nan if value is None else float(value))
    return np.asarray(out, np.float64)


def _axes(records: list[dict[str, Any]]) -> dict[str, np.ndarray]:
    """The x values of records: env steps and wall time, and episodes per seed (the run's mean)."""
    keys = {"env_steps": "env_steps", "wall_s": "wall_s", "episodes": "episodes_total"}
    return {axis: np.array([r.get(k, np.nan) for r in records], np.float64) for axis, k in keys.items()}


def run_curves(run_dir: str | Path, label: str | None = None) -> dict[str, Any]:
    """One run's training and evaluation curves per seed, and what they ran."""
    run = RunDir.open(run_dir)
    config = run.read_config()
    records = run.read_metrics()
    if not records:
        raise FileNotFoundError(f"run {str(run.path)!r} has no metrics yet (metrics.jsonl is empty or missing)")
    label = label or config.agent.variant
    seeds = 1 if config.agent.algorithm == "ppo" else config.train.num_seeds
    evals = [r for r in records if "eval/episode_return" in r]
    train_curves, eval_curves = [], []
    for s in range(seeds):
        if config.agent.algorithm != "ppo":
            train_curves.append(Curve(label, _axes(records), _values(records, "episode_return_mean", s)))
        if evals:
            eval_curves.append(Curve(label, _axes(evals), _values(evals, "eval/episode_return", s)))
    return {
        "label": label,
        "run_dir": str(run.path),
        "seeds": seeds,
        "train": train_curves,
        "eval": eval_curves,
        "env_steps": int(records[-1]["env_steps"]),
        "wall_s": float(records[-1]["wall_s"]),
        "sps_median": float(np.median([r["sps"] for r in records if r.get("sps")] or [np.nan])),
    }


def group_runs(run_dirs: list[str | Path], labels: list[str] | None = None) -> dict[str, list[dict[str, Any]]]:
    """Runs grouped by label (``labels`` one per run, or each run's variant)."""
    if labels and len(labels) != len(run_dirs):
        raise ValueError(f"--label given {len(labels)} times for {len(run_dirs)} runs: give one per run or none")
    groups: dict[str, list[dict[str, Any]]] = {}
    for i, d in enumerate(run_dirs):
        info = run_curves(d, labels[i] if labels else None)
        groups.setdefault(info["label"], []).append(info)
    return groups


def _final(curves: list[Curve], points: int) -> list[float]:
    out = []
    for c in curves:
        y = c.y[np.isfinite(c.y)]
        if len(y):
            out.append(float(y[-points:].mean()))
    return out


def _mean_sd(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"mean": None, "sd": None}
    return {"mean": float(np.mean(values)), "sd": float(np.std(values))}


def summarize(groups: dict[str, list[dict[str, Any]]]) -> dict[str, dict[str, Any]]:
    """Per group: seeds, env steps, wall time, final training and evaluation return (mean, SD over seeds)."""
    out = {}
    for label, runs in groups.items():
        train = [c for r in runs for c in r["train"]]
        evals = [c for r in runs for c in r["eval"]]
        out[label] = {
            "runs": [r["run_dir"] for r in runs],
            "seeds": sum(r["seeds"] for r in runs),
            "env_steps_per_seed": max(r["env_steps"] for r in runs),
            "wall_min_per_run": [round(r["wall_s"] / 60.0, 2) for r in runs],
            "sps_median": [r["sps_median"] for r in runs],
            "final_train_return": _mean_sd(_final(train, LAST_POINTS)),
            "final_eval_return": _mean_sd(_final(evals, 1)),
            "best_eval_return": _mean_sd([float(np.nanmax(c.y)) for c in evals if np.isfinite(c.y).any()]),
        }
    return out


def format_summary(summary: dict[str, dict[str, Any]]) -> str:
    def ms(d):
        return "-" if d["mean"] is None else f"{d['mean']:8.2f} +/- {d['sd']:5.2f}"

    lines = [f"{'group':<10}{'seeds':>6}{'env steps':>11}{'wall min (per run)':>20}  {'final train return':>20}"
             f"  {'final eval return':>20}  {'best eval return':>20}"]  # fmt: skip
    for label, s in summary.items():
        wall = "/".join(f"{w:.1f}" for w in s["wall_min_per_run"])
        lines.append(f"{label:<10}{s['seeds']:>6}{s['env_steps_per_seed']:>11,}{wall:>20}  "
                     f"{ms(s['final_train_return']):>20}  {ms(s['final_eval_return']):>20}  "
                     f"{ms(s['best_eval_return']):>20}")  # fmt: skip
    return "\n".join(lines)


def compare_runs(run_dirs: list[str | Path], out_dir: str | Path, labels: list[str] | None = None,
                 smooth: int = 5, log=print) -> dict[str, Any]:  # fmt: skip
    """Fig. 8 for ``run_dirs``: training return vs episodes / env steps / wall time, evaluation
    return vs env steps / wall time, and ``comparison.json`` (summary and the figure paths)."""
    groups = group_runs(run_dirs, labels)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    train = {
        label: [Curve(c.label, c.x, figures.smooth(c.y, smooth)) for r in runs for c in r["train"]]
        for label, runs in groups.items()
    }
    train = {k: v for k, v in train.items() if v}
    evals = {label: [c for r in runs for c in r["eval"]] for label, runs in groups.items()}
    evals = {k: v for k, v in evals.items() if v}
    note = f" (moving mean over {smooth} chunks)" if smooth > 1 else ""
    for axis in ("episodes", "env_steps", "wall_s"):
        if train:
            paths += figures.learning_curves(train, axis, out_dir / f"train_return_vs_{axis}",
                                             title="training episodes" + note)  # fmt: skip
    for axis in ("env_steps", "wall_s"):
        if evals:
            paths += figures.learning_curves(evals, axis, out_dir / f"eval_return_vs_{axis}",
                                             title="deterministic evaluation", ylabel="evaluation return")  # fmt: skip
    summary = summarize(groups)
    result = {"summary": summary, "figures": [str(p) for p in paths], "smooth": smooth}
    write_json(out_dir / "comparison.json", result)
    log(format_summary(summary))
    log(f"wrote {len(paths)} figure files and comparison.json to {out_dir}")
    return result


GAIT_COLUMNS = (  # (header, basics key or joint, format)
    ("survival (s)", "survival_s_mean", "{:.2f}"), ("falls", "falls", "{}"),
    ("speed (m/s)", "walking_speed_mps", "{:.2f}"), ("step SI (%)", "step_length_symmetry_index", "{:.1%}"),
    ("metabolic/step", "metabolic_proxy", "{:.4f}"),
    ("metabolic/m", "metabolic_proxy_per_m", "{:.4f}"),
)  # fmt: skip
GAIT_JOINTS = {"hip_flexion": "RMSE hip flex", "knee_flexion": "RMSE knee", "ankle_dorsiflexion": "RMSE ankle",
               "hip_adduction": "RMSE hip add"}  # fmt: skip
RATIO_KEYS = ("step_length_symmetry_index", "metabolic_proxy", "metabolic_proxy_per_m")


def compare_gait(run_dirs: list[str | Path], labels: list[str] | None = None) -> list[dict[str, Any]]:
    """One row per run from its ``eval/gait_metrics.json``: survival, falls, speed, step-length
    symmetry index, metabolic proxy, joint RMSE (SD, both legs' cycles) and the gait cycles; and
    ``ratio``: each of the symmetry index, metabolic proxy and RMSE over the first run's."""
    if labels and len(labels) != len(run_dirs):
        raise ValueError(f"--label given {len(labels)} times for {len(run_dirs)} runs: give one per run or none")
    rows = []
    for i, d in enumerate(run_dirs):
        path = Path(d) / "eval" / "gait_metrics.json"
        if not path.is_file():
            raise FileNotFoundError(f"{path} not found: run `atsd3 evaluate {d}` first")
        data = json.loads(path.read_text())
        b, metrics = data["basics"], data["metrics"]["both"]
        rmse = {j: None if metrics is None else metrics[j]["rmse_sd"] for j in GAIT_JOINTS}
        label = labels[i] if labels else Path(d).name
        rows.append({"label": label, "run_dir": str(d), "cycles": data["cycles"]["both"],
                     "basics": {k: b.get(k) for _, k, _ in GAIT_COLUMNS}, "rmse_sd": rmse})  # fmt: skip
    ref = rows[0]

    def ratio(value, base):
        return None if value is None or base in (None, 0) else value / base

    for row in rows:
        row["ratio"] = {k: ratio(row["basics"][k], ref["basics"][k]) for k in RATIO_KEYS}
        row["ratio"].update({f"rmse_{j}": ratio(row["rmse_sd"][j], ref["rmse_sd"][j]) for j in GAIT_JOINTS})
    return rows


def format_gait_comparison(rows: list[dict[str, Any]]) -> str:
    """The rows of ``compare_gait`` as a text table, then the ratios to the first run."""

    def cell(value, fmt):
        return "-" if value is None else fmt.format(value).rstrip("%") if fmt.endswith("%}") else fmt.format(value)

    width = max(12, *(len(r["label"]) for r in rows)) + 2
    joints = list(GAIT_JOINTS.values())
    header = "".ljust(width) + "".join(h.rjust(15) for h, _, _ in GAIT_COLUMNS) + "".join(h.rjust(14) for h in joints)
    lines = [header + "cycles".rjust(8)]
    for r in rows:
        values = "".join(cell(r["basics"][k], f).rjust(15) for _, k, f in GAIT_COLUMNS)
        rmse = "".join(cell(r["rmse_sd"][j], "{:.2f}").rjust(14) for j in GAIT_JOINTS)
        lines.append(r["label"].ljust(width) + values + rmse + str(r["cycles"]).rjust(8))
    lines += ["", f"ratio to {rows[0]['label']}:"]
    keys = [*RATIO_KEYS, *(f"rmse_{j}" for j in GAIT_JOINTS)]
    lines.append("".ljust(width) + "".join(k.replace("_proxy", "").rjust(24) for k in keys))
    for r in rows[1:]:
        lines.append(r["label"].ljust(width) + "".join(cell(r["ratio"][k], "{:.2f}").rjust(24) for k in keys))
    return "\n".join(lines)

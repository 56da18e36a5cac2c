"""``atsd3 report``: one self-contained HTML page for a run (figures embedded as PNG data).

It holds the config, the learning curves (training and evaluation return), the reward terms over
training, the returns and the gait table in the layout of the paper's Tables 3-4 as HTML tables
(per leg and pooled, in normative SD units, the best joint of each row in bold; each also as a CSV
next to the page, ``<report>_gait.csv`` and ``<report>_summary.csv``, and as a download link in
it), the Figs. 9-10 joint plots and the muscle patterns, and the run's speed figures (compile
time, env steps/s, chunk times).
The gait part comes from ``eval/gait_metrics.json``; ``atsd3 report`` runs the evaluation first
when the run has none.
"""

from __future__ import annotations

import base64
import csv
import html
import io
import json
import re
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from atsd3_jax.analysis import compare, figures, gait
from atsd3_jax.config import flatten, to_dict
from atsd3_jax.training.run_dir import RunDir


def speed_figures(run: RunDir, records: list[dict[str, Any]]) -> dict[str, Any]:
    """Compile time (from the log), env steps/s, chunk seconds and updates of a run."""
    text = run.read_console()
    compiles = [float(x) for x in re.findall(r"compiled in ([\d.]+) s", text)]
    sps = [r["sps"] for r in records if r.get("sps")]
    chunk = [r["chunk_s"] for r in records if r.get("chunk_s")]
    return {
        "compile_s": compiles,
        "env_steps_per_s_median": float(np.median(sps)) if sps else None,
        "env_steps_per_s_range": [float(min(sps)), float(max(sps))] if sps else None,
        "chunk_s_median": float(np.median(chunk)) if chunk else None,
        "chunks": len(records),
        "env_steps_per_seed": records[-1]["env_steps"] if records else 0,
        "wall_min": records[-1]["wall_s"] / 60.0 if records else 0.0,
        "updates_total": float(sum(r.get("updates", 0) for r in records)),
    }


def _img(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode()
    return f'<img alt="{html.escape(path.stem)}" src="data:image/png;base64,{data}" style="max-width:100%">'


def _table(rows: list[tuple[str, Any]]) -> str:
    cell = "<tr><td><code>{}</code></td><td>{}</td></tr>"
    body = "".join(cell.format(html.escape(str(k)), html.escape(str(v))) for k, v in rows)
    return f"<table>{body}</table>"


def html_table(header: list[str], rows: list[list[Any]], caption: str = "", best: set[tuple[int, int]] = frozenset(),
               css_class: str = "data") -> str:  # fmt: skip
    """A data table: ``header`` cells, ``rows`` of cells (strings, escaped here), the (row, column)
    cells in ``best`` highlighted (bold, class ``best``)."""
    head = "".join(f"<th scope='col'>{html.escape(str(h))}</th>" for h in header)
    body = []
    for i, row in enumerate(rows):
        cells = []
        for j, value in enumerate(row):
            text = html.escape(str(value))
            cells.append(f"<td class='best'><strong>{text}</strong></td>" if (i, j) in best else f"<td>{text}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    cap = f"<caption>{html.escape(caption)}</caption>" if caption else ""
    return f"<table class='{css_class}'>{cap}<thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def csv_text(header: list[str], rows: list[list[Any]]) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return out.getvalue()


def _csv_link(text: str, filename: str) -> str:
    """A link that saves ``text`` as ``filename`` (a data URI: the page stays self-contained)."""
    data = base64.b64encode(text.encode()).decode()
    return (f"<p class='csv'><a download='{html.escape(filename)}' href='data:text/csv;base64,{data}'>"
            f"download as CSV ({html.escape(filename)})</a></p>")  # fmt: skip


def gait_table(analysis: dict[str, Any]) -> tuple[list[str], list[list[Any]], set[tuple[int, int]]]:
    """The paper's Tables 3-4 as a data table: per leg, then pooled, one row per metric; the best
    joint of each row (lowest error, most of the cycle within 1 SD) marked in ``best``."""
    header = ["leg", "gait cycles", "metric", *(gait.JOINT_LABELS[j] for j in gait.TABLE_JOINTS)]
    rows, best = [], set()
    for i, row in enumerate(gait.table_rows(analysis)):
        values = list(row["values"].values())
        known = [(v, k) for k, v in enumerate(values) if v is not None and np.isfinite(v)]
        shown = dict((k, v) for v, k in known)
        cells = [row["format"].format(shown[k]).rstrip("%") if k in shown else "-" for k in range(len(values))]
        rows.append([row["leg_title"], row["cycles"], row["metric"], *cells])
        if len(known) > 1:
            target = min(known)[0] if row["better"] == "min" else max(known)[0]
            best |= {(i, 3 + k) for v, k in known if v == target}
    return header, rows, best


def summary_table(summary: dict[str, dict[str, Any]]) -> tuple[list[str], list[list[Any]], set[tuple[int, int]]]:
    """``compare.summarize``'s groups as a data table, the highest return of each column marked
    (with more than one group)."""
    header = ["group", "seeds", "env steps per seed", "wall (min per run)", "final training return",
              "final evaluation return", "best evaluation return"]  # fmt: skip
    keys = ("final_train_return", "final_eval_return", "best_eval_return")
    rows = []
    for label, s in summary.items():
        returns = ["-" if s[k]["mean"] is None else f"{s[k]['mean']:.2f} ± {s[k]['sd']:.2f}" for k in keys]
        wall = "/".join(f"{w:.1f}" for w in s["wall_min_per_run"])
        rows.append([label, s["seeds"], f"{s['env_steps_per_seed']:,}", wall, *returns])
    best = set()
    if len(summary) > 1:
        for j, key in enumerate(keys):
            means = [(s[key]["mean"], i) for i, s in enumerate(summary.values()) if s[key]["mean"] is not None]
            if means:
                top = max(means)[0]
                best |= {(i, 4 + j) for m, i in means if m == top}
    return header, rows, best


def basics_table(basics: dict[str, Any]) -> tuple[list[str], list[list[Any]]]:
    """Survival, speed and step measures of the evaluated episodes (``gait.gait_basics``)."""

    def num(x, fmt):
        return "-" if x is None else fmt.format(x)

    b = basics
    rows = [["episodes", f"{b['episodes']} x {b['recorded_s']:.1f} s"],
            ["survival (s): mean, min", f"{b['survival_s_mean']:.2f}, {b['survival_s_min']:.2f}"],
            ["falls", b["falls"]],
            ["walking speed (m/s), target", f"{b['walking_speed_mps']:.2f}, {b['target_speed_mps']:.2f}"],
            ["|v - v_target| (m/s)", f"{b['velocity_error_mps']:.2f}"],
            ["cadence (steps/min)", num(b["cadence_steps_per_min"], "{:.0f}")],
            ["stride time (s), length (m)",
             f"{num(b['stride_time_s'], '{:.2f}')}, {num(b['stride_length_m'], '{:.2f}')}"],
            ["step length (m)", num(b["step_length_m"], "{:.2f}")],
            ["stance (% of the cycle)", num(b["stance_fraction"], "{:.0%}").rstrip("%")],
            ["step length right, left (m)",
             f"{num(b.get('step_length_right_m'), '{:.2f}')}, {num(b.get('step_length_left_m'), '{:.2f}')}"],
            ["step length symmetry index (%)",
             num(b.get("step_length_symmetry_index"), "{:.1%}").rstrip("%")]]  # fmt: skip
    if b.get("metabolic_proxy") is not None:
        rows.append(["metabolic proxy: per step, per m",
                     f"{b['metabolic_proxy']:.4f}, {num(b.get('metabolic_proxy_per_m'), '{:.4f}')}"])  # fmt: skip
    for joint, torque in (b.get("exo_torque_abs_mean_nm") or {}).items():
        rows.append([f"exo {joint}: mean |torque| (N m), positive power (W)",
                     f"{torque:.1f}, {b['exo_positive_power_w'][joint]:.1f}"])  # fmt: skip
    return ["measure", "value"], rows


def _es_section(config, records: list[dict[str, Any]], tmp: Path) -> str:
    """The CMA-ES part: generations, population, wall time, the fitness curve and the parameters."""
    e = config.es
    head = (f"<h2>CMA-ES over the reflex controller</h2><p>{e.controller} controller, "
            f"{'fixed quirks' if e.fix_quirks else 'osim-rl quirks'}, start <code>{html.escape(e.init_params)}</code>, "
            f"optimising {e.optimise} parameters; population {e.population} x {e.episodes} episodes of "
            f"{e.episode_seconds} s, fitness {e.fitness}.</p>")  # fmt: skip
    if not records:
        return head + "<p>No generations: the run's policy is its start parameters.</p>"
    last = records[-1]
    rows = [("generations", last["generation"]), ("env steps", f"{last['env_steps']:,}"),
            ("wall time (min)", f"{last['wall_s'] / 60:.1f}"),
            ("best fitness so far", f"{last['fitness_best_so_far']:.2f}"),
            ("survival (last generation)", f"{last['survival']:.2f}"), ("sigma", f"{last['sigma']:.4f}")]  # fmt: skip
    return head + _table(rows) + _img(figures.es_curves(records, tmp / "es")[0])


def write_report(run_dir: str | Path, out: str | Path | None = None, log=print, **evaluate_kwargs) -> Path:
    """Write ``<run>/report.html`` (or ``out``); evaluates the run first if it has no gait metrics."""
    run = RunDir.open(run_dir)
    config = run.read_config()
    records = run.read_metrics()
    es_run = config.agent.algorithm == "cmaes"
    if not records and not es_run:  # a CMA-ES run of 0 generations records its start parameters only
        raise FileNotFoundError(f"run {str(run.path)!r} has no metrics (metrics.jsonl is empty or missing)")
    gait_json = run.path / "eval" / "gait_metrics.json"
    if config.env_name == "l2m2019" and not gait_json.is_file():
        from atsd3_jax.analysis.evaluation import evaluate_run

        log(f"{gait_json} not found: evaluating the run first")
        evaluate_run(run.path, log=log, **evaluate_kwargs)
    sections = [f"<h1>atsd3-jax run: {html.escape(config.agent.variant)} on {html.escape(config.env_name)}</h1>",
                f"<p><code>{html.escape(str(run.path))}</code></p>"]  # fmt: skip
    speed = speed_figures(run, records)
    out = Path(out) if out is not None else run.path / "report.html"
    csv_files: dict[str, str] = {}  # name -> CSV text, written next to the report
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        info = {"train": [], "eval": []} if es_run else compare.run_curves(run.path)
        groups = {info["label"]: info["train"]} if info["train"] else {}
        if es_run:
            sections.append(_es_section(config, records, tmp))
        else:
            sections.append("<h2>Learning curves</h2>")
        if groups:
            sections.append(_img(figures.learning_curves(groups, "env_steps", tmp / "train", "training episodes")[0]))
        if info["eval"]:
            evals = {info["label"]: info["eval"]}
            title = "deterministic evaluation"
            paths = figures.learning_curves(evals, "env_steps", tmp / "eval", title, "evaluation return")
            sections.append(_img(paths[0]))
        if any(k.startswith("reward/") for r in records for k in r):
            sections.append(_img(figures.reward_terms(records, tmp / "terms")[0]))
        diagnostics = None if es_run else figures.learner_diagnostics(records, tmp / "diagnostics")
        if diagnostics:
            sections.append("<h3>What moves as it trains</h3>")
            sections.append(_img(diagnostics[0]))
        if not es_run:
            header, rows, best = summary_table(compare.summarize({info["label"]: [info]}))
            sections.append(html_table(header, rows, "Returns (mean ± SD over seeds)", best, "data summary"))
            csv_files["summary"] = csv_text(header, rows)
            sections.append(_csv_link(csv_files["summary"], f"{out.stem}_summary.csv"))
        if gait_json.is_file():
            analysis = json.loads(gait_json.read_text())
            sections.append("<h2>Gait against the normative data (Tables 3-4, Figs. 9-10)</h2>")
            r = analysis.get("run", {})
            sections.append(f"<p>{r.get('episodes')} episodes x {r.get('seconds')} s, seed {r.get('seed')}, "
                            "deterministic policy.</p>")  # fmt: skip
            header, rows, best = gait_table(analysis)
            dropped = ", ".join(f"{v} {k}" for k, v in analysis["dropped_cycles"].items())
            caption = (f"Joint angles against Schwartz et al. 2008 ({analysis['speed_group']} speed group): RMSE and "
                       "MAE in units of the normative SD (the error at each point of the gait cycle divided by the "
                       "normative SD there), and in degrees; within 1 SD: % of the cycle inside mean ± 1 SD. "
                       f"In bold: the best joint of each row. Cycles dropped: {dropped}.")  # fmt: skip
            sections.append(html_table(header, rows, caption, best, "data gait"))
            csv_files["gait"] = csv_text(header, rows)
            sections.append(_csv_link(csv_files["gait"], f"{out.stem}_gait.csv"))
            header, rows = basics_table(analysis["basics"])
            sections.append(html_table(header, rows, "The evaluated episodes", css_class="data basics"))
            sections.append(_img(figures.joint_cycles(analysis, tmp / "joints")[0]))
            sections.append(_img(figures.muscle_patterns(analysis, tmp / "muscles")[0]))
            if analysis.get("exo_cycle"):
                sections.append(_img(figures.exo_profiles(analysis, tmp / "exo")[0]))
        sections.append("<h2>Speed</h2>")
        sections.append(_table([(k, v) for k, v in speed.items()]))
        sections.append("<h2>Config</h2>")
        sections.append(_table(list(flatten(to_dict(config)).items())))
    page = ("<!doctype html><html><head><meta charset='utf-8'><title>atsd3-jax report</title><style>"
            "body{font-family:sans-serif;max-width:1000px;margin:auto} td{padding:2px 8px;border-bottom:1px solid #ddd}"
            "table.data{border-collapse:collapse;margin:8px 0} table.data th{border-bottom:2px solid #444;"
            "padding:2px 8px;text-align:right} table.data td{text-align:right;font-variant-numeric:tabular-nums}"
            "table.data th:first-child,table.data td:first-child{text-align:left} td.best{background:#e8f4e8}"
            "caption{caption-side:top;text-align:left;font-size:90%;color:#333;padding:4px 0}"
            "pre{background:#f6f6f6;padding:8px;overflow-x:auto}</style></head><body>"
            + "\n".join(sections) + "</body></html>\n")  # fmt: skip
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(page)
    for name, text in csv_files.items():
        (out.parent / f"{out.stem}_{name}.csv").write_text(text)
    log(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB)" + (" and its tables as CSV" if csv_files else ""))
    return out

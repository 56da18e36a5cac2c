"""``atsd3 report``: one self-contained HTML page for a run (figures embedded as PNG data).

It holds the config, the learning curves (training and evaluation return), the reward terms over
training, the gait table in the layout of the paper's Tables 3-4 with the Figs. 9-10 joint plots
and the muscle patterns, and the run's speed figures (compile time, env steps/s, chunk times).
The gait part comes from ``eval/gait_metrics.json``; ``atsd3 report`` runs the evaluation first
when the run has none.
"""

from __future__ import annotations

import base64
import html
import json
import re
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from atsd3_jax import compare, figures, gait
from atsd3_jax.config import flatten, to_dict
from atsd3_jax.run import RunDir


def speed_figures(run: RunDir, records: list[dict[str, Any]]) -> dict[str, Any]:
    """Compile time (from the log), env steps/s, chunk seconds and updates of a run."""
    log = run.path / "console.log"
    text = log.read_text() if log.is_file() else ""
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
        from atsd3_jax.evaluation import evaluate_run

        log(f"{gait_json} not found: evaluating the run first")
        evaluate_run(run.path, log=log, **evaluate_kwargs)
    sections = [f"<h1>atsd3-jax run: {html.escape(config.agent.variant)} on {html.escape(config.env_name)}</h1>",
                f"<p><code>{html.escape(str(run.path))}</code></p>"]  # fmt: skip
    speed = speed_figures(run, records)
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
        if not es_run:
            summary = compare.summarize({info["label"]: [info]})[info["label"]]
            sections.append(f"<pre>{html.escape(compare.format_summary({info['label']: summary}))}</pre>")
        if gait_json.is_file():
            analysis = json.loads(gait_json.read_text())
            sections.append("<h2>Gait against the normative data (Tables 3-4, Figs. 9-10)</h2>")
            r = analysis.get("run", {})
            sections.append(f"<p>{r.get('episodes')} episodes x {r.get('seconds')} s, seed {r.get('seed')}, "
                            "deterministic policy.</p>")  # fmt: skip
            sections.append(f"<pre>{html.escape(gait.format_table(analysis))}</pre>")
            sections.append(_img(figures.joint_cycles(analysis, tmp / "joints")[0]))
            sections.append(_img(figures.muscle_patterns(analysis, tmp / "muscles")[0]))
        sections.append("<h2>Speed</h2>")
        sections.append(_table([(k, v) for k, v in speed.items()]))
        sections.append("<h2>Config</h2>")
        sections.append(_table(list(flatten(to_dict(config)).items())))
    page = ("<!doctype html><html><head><meta charset='utf-8'><title>atsd3-jax report</title><style>"
            "body{font-family:sans-serif;max-width:1000px;margin:auto} td{padding:2px 8px;border-bottom:1px solid #ddd}"
            "pre{background:#f6f6f6;padding:8px;overflow-x:auto}</style></head><body>"
            + "\n".join(sections) + "</body></html>\n")  # fmt: skip
    out = Path(out) if out is not None else run.path / "report.html"
    out.write_text(page)
    log(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB)")
    return out

"""Copy a finished (or stopped) off-policy run into ``benchmarks/results`` as a small record: its
config, metrics log and evaluated gait table, and the policy of one checkpoint as
``policy.msgpack.gz`` (``atsd3_jax.agents.sd3.checkpoint``: the parameters acting needs, no
optimiser state, target networks or replay buffer): what ``load_policy`` and ``atsd3 evaluate``
read. A record cannot be resumed; the run directory can. A record is packed: ``metrics.jsonl.gz``
(``RunDir.read_metrics`` reads it), the config as ``config.yaml`` alone (what ``RunDir.read_config``
reads; the run's ``config.json`` twin dropped), logs gzip'd, JSON without indentation and with floats at 9
significant digits (every float32 exactly), the gait tables without their ``cycle_list`` (which steps each
cycle spans: the rollout's detail, read by nothing), figures as 256-colour PNGs (an SVG twin dropped), a
CMA-ES record's ``params_mean.txt`` dropped where it equals ``params_best.txt`` (a set recorded as a run). Absolute
paths of this machine (the repository's, the home directory's) are rewritten.

    python benchmarks/ship_record.py runs/exo_hemiparetic_right benchmarks/results/patients/exo_hemiparetic_right
    python benchmarks/ship_record.py runs/adjust3d benchmarks/results/adjust3d --checkpoint 538
    python benchmarks/ship_record.py --slim benchmarks/results/RECORD   # a record shipped before, in place
    python benchmarks/ship_record.py --pack benchmarks/results/comparison/runs/*  # history records, in place
    python benchmarks/ship_record.py --evaluations runs/paper_mode_hold benchmarks/results/paper_mode/hold

The checkpoint defaults to the one ``atsd3 evaluate`` used (``eval/gait_metrics.json``'s
``run.checkpoint``, else the run's latest); the destination must not exist yet. ``--slim``
converts a record shipped before (a buffer-less orbax checkpoint in ``checkpoints/``) to
``policy.msgpack.gz``, removes the checkpoint and packs the record; the policy acts the same
(tested); on a record that has ``policy.msgpack.gz`` it drops what acting never reads (an
older file's autoencoder decoder); on a CMA-ES record it drops the checkpoints (its policy is
``params_best.txt``, checked against the last one; it no longer resumes). ``--pack`` packs
records in place; it leaves a record that holds
a learner's checkpoints as it is, and packs a CMA-ES run around its small checkpoints (it resumes:
``RunDir.unpack``). ``--evaluations`` ships a run's course without a policy: its config and
``evaluations.json.gz``, one row per in-training evaluation (``evaluation_rows``), for a target on
how a run went rather than on where it ended.
"""

from __future__ import annotations

import argparse
import gzip
import json
import shutil
from pathlib import Path

from atsd3_jax.analysis.records import write_json

ROOT = Path(__file__).resolve().parents[1]
RECORD_FILES = ("config.yaml", "metrics.jsonl")


def ship(run_dir: Path, dest: Path, step: int | None = None) -> int:
    """Write the record of ``run_dir`` at checkpoint ``step`` into ``dest``; returns the step."""
    _refuse_existing(dest)
    gait = run_dir / "eval" / "gait_metrics.json"
    if not gait.is_file():
        raise SystemExit(f"{run_dir} has no eval/gait_metrics.json: run `atsd3 evaluate {run_dir}` first")
    evaluated = json.loads(gait.read_text()).get("run", {}).get("checkpoint")
    step = step if step is not None else evaluated
    config, learner, pool, step = _policy_items(run_dir, step)
    dest.mkdir(parents=True)
    for name in RECORD_FILES:
        shutil.copy2(run_dir / name, dest / name)
    shutil.copy2(gait, dest / "gait_metrics.json")
    _write_policy(dest, config, learner, pool, step)
    pack(dest)
    return step


EVALUATION_KEYS = ("env_steps", "wall_s", "rollback_seeds")
# the figures an evaluation row keeps (and their ``_per_seed`` lists where a run has several seeds)
EVALUATION_FIGURES = ("eval/episode_return", "eval/walked", "eval/gait_cycle_rmse_sd", "eval/q_overestimation")


def evaluation_rows(run_dir: Path) -> dict:
    """The in-training evaluations of ``run_dir``: its control step, time budget and, per
    evaluation, ``EVALUATION_FIGURES`` (per seed too where it has several seeds), the mean survival
    (s) and whether it rolled the learner back."""
    from atsd3_jax.training.run_dir import RunDir

    run = RunDir.open(run_dir)
    config = run.read_config()
    rows = []
    for line in run.read_metrics():
        if "eval/episode_length" not in line:
            continue
        several = len(line.get("eval/episode_return_per_seed", [0])) > 1
        keys = (*EVALUATION_KEYS, *EVALUATION_FIGURES, *(f"{k}_per_seed" for k in EVALUATION_FIGURES if several))
        row = {k: line[k] for k in keys if k in line}
        row["survival_s_mean"] = line["eval/episode_length"] * config.env.ctrl_dt  # the episodes' mean length
        rows.append(row)
    if not rows:
        raise SystemExit(f"{run_dir} has no in-training evaluations in its metrics")
    return {"ctrl_dt": config.env.ctrl_dt, "time_budget_s": config.train.time_budget_s, "evaluations": rows}


def ship_evaluations(run_dir: Path, dest: Path) -> int:
    """Write ``dest``: the run's config and ``evaluations.json.gz`` (packed JSON, gzip'd); returns
    the evaluations' count."""
    _refuse_existing(dest)
    data = evaluation_rows(run_dir)
    dest.mkdir(parents=True)
    shutil.copy2(run_dir / "config.yaml", dest / "config.yaml")
    write_json(dest / "evaluations.json", data)
    pack(dest)
    _gzip_in_place(dest / "evaluations.json")
    return len(data["evaluations"])


def _gzip_in_place(path: Path) -> None:
    """Replace ``path`` with ``path.gz`` (reproducible: no timestamp)."""
    path.with_name(path.name + ".gz").write_bytes(gzip.compress(path.read_bytes(), compresslevel=9, mtime=0))
    path.unlink()


def _refuse_existing(dest: Path) -> None:
    if dest.exists():
        raise SystemExit(f"{dest} exists: ship a record into a new directory")


def slim(record: Path) -> int:
    """Convert a record shipped with a buffer-less checkpoint to ``policy.msgpack.gz``, in place; a
    record that has one already loses what its acting never reads (``repack_policy``)."""
    from atsd3_jax.agents.sd3.checkpoint import POLICY_FILE, repack_policy
    from atsd3_jax.training.run_dir import RunDir

    if _resumable_es(record):
        return _slim_es(record)
    if (record / POLICY_FILE).is_file() and not (record / "checkpoints").is_dir():
        repack_policy(record / POLICY_FILE, RunDir.open(record).read_config())
        return json.loads((record / "policy.json").read_text())["checkpoint"]
    config, learner, pool, step = _policy_items(record, None)
    _write_policy(record, config, learner, pool, step)
    shutil.rmtree(RunDir.open(record).checkpoint_dir)
    pack(record)
    return step


def _slim_es(record: Path) -> int:
    """A CMA-ES record without its checkpoints: its policy is ``params_best.txt`` (checked equal to
    the last checkpoint's best parameters first) and its config. It no longer resumes."""
    import numpy as np

    from atsd3_jax.agents import reflex
    from atsd3_jax.training.checkpoint import Checkpoints

    source = Checkpoints(record / "checkpoints", create=False)
    try:
        step = source.latest()
        best = np.asarray(source.meta(step)["best_params"], np.float64)
    finally:
        source.close()
    if not np.array_equal(best, np.asarray(reflex.load_params(record / "params_best.txt"), np.float64)):
        raise SystemExit(f"{record}: params_best.txt is not checkpoint {step}'s best: left as it is")
    shutil.rmtree(record / "checkpoints")
    (record / "policy.json").write_text(json.dumps({"checkpoint": step, "file": "params_best.txt"}) + "\n")
    pack(record)
    return step


def pack(record: Path) -> bool:
    """Pack a record in place (see the module's docstring); False for one that holds a learner's
    checkpoints (ship it instead). A CMA-ES run's checkpoints are small and stay: ``--resume``
    unpacks what it appends to (``RunDir.unpack``)."""
    if any(not _resumable_es(p.parent) for p in [record / "checkpoints", *record.rglob("checkpoints")] if p.is_dir()):
        return False
    _relative_paths(record)
    for path in record.rglob("config.json"):  # the run's JSON twin of config.yaml, which is what is read
        if path.with_name("config.yaml").is_file():
            path.unlink()
    for path in [*record.rglob("metrics.jsonl"), *record.rglob("*.log")]:
        _gzip_in_place(path)
    for path in record.rglob("*.json"):
        data = json.loads(path.read_text())
        if path.name.startswith("gait_metrics"):
            data.pop("cycle_list", None)  # per-cycle step ranges: the rollout's detail, which no reader uses
        write_json(path, data)
    for path in record.rglob("params_mean.txt"):  # a record of one set (es.generations=0): its twin of the best
        best = path.with_name("params_best.txt")
        if not path.with_name("checkpoints").is_dir() and best.is_file() and best.read_bytes() == path.read_bytes():
            path.unlink()
    for path in record.rglob("*.svg"):
        if path.with_suffix(".png").is_file():
            path.unlink()
    for path in record.rglob("*.png"):
        _palette_png(path)
    return True


def _resumable_es(run_dir: Path) -> bool:
    """Whether ``run_dir`` is a CMA-ES run (its config.yaml says so)."""
    import yaml

    config = run_dir / "config.yaml"
    return config.is_file() and (yaml.safe_load(config.read_text()).get("agent") or {}).get("algorithm") == "cmaes"


def _palette_png(path: Path) -> None:
    """Re-encode a figure as a 256-colour optimised PNG where that is smaller (a line plot's colours
    fit a palette; about a third of matplotlib's RGBA file)."""
    import io

    from PIL import Image

    with Image.open(path) as image:
        if image.mode == "P":
            return
        out = io.BytesIO()
        image.convert("RGB").quantize(256, method=Image.Quantize.MEDIANCUT).save(out, "PNG", optimize=True)
    if out.tell() < path.stat().st_size:
        path.write_bytes(out.getvalue())


def _policy_items(run_dir: Path, step: int | None):
    """(the run's config, the learner state of every seed, the attention pool or None, the step) at
    checkpoint ``step`` (None: the latest) of an off-policy run."""
    from atsd3_jax.agents.sd3.checkpoint import read_acting
    from atsd3_jax.training.checkpoint import Checkpoints
    from atsd3_jax.training.run_dir import RunDir

    run = RunDir.open(run_dir)
    config = run.read_config()
    if config.agent.algorithm in ("ppo", "cmaes"):
        raise SystemExit(f"{run_dir} is a {config.agent.algorithm} run: copy it whole (its checkpoints are small)")
    source = Checkpoints(run.checkpoint_dir, create=False)
    try:
        step = source.latest() if step is None else step
        if step not in source.steps():
            raise SystemExit(f"{run_dir} has no checkpoint {step} (it has {source.steps()})")
        _, learner, pool = read_acting(config, source, step)
    finally:
        source.close()
    return config, learner, pool, step


def _write_policy(dest: Path, config, learner, pool, step: int) -> None:
    from atsd3_jax.agents.sd3.checkpoint import save_policy

    save_policy(dest, config, learner, pool)
    (dest / "policy.json").write_text(json.dumps({"checkpoint": step, "file": "policy.msgpack.gz"}) + "\n")


def _relative_paths(dest: Path) -> None:
    """Rewrite this machine's absolute paths: the repository's (orbax's commit notes) as relative
    ones, the home directory's (the compilation cache's line in a log) as ``~``."""
    prefixes = {str(ROOT) + "/": "", str(Path.home()) + "/": "~/"}
    for path in dest.rglob("*"):
        if path.is_file() and path.stat().st_size < 10_000_000:
            try:
                text = path.read_text()
            except UnicodeDecodeError:
                continue
            new = text
            for prefix, replacement in prefixes.items():
                new = new.replace(prefix, replacement)
            if new != text:
                path.write_text(new)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", type=Path, nargs="+", help="RUN DEST; with --slim or --pack: the records")
    parser.add_argument("--checkpoint", type=int, default=None)
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--slim", action="store_true", help="convert older records to policy.msgpack.gz in place")
    mode.add_argument("--pack", action="store_true", help="pack records in place")
    mode.add_argument("--evaluations", action="store_true", help="RUN DEST: its config and evaluations alone")
    args = parser.parse_args(argv)
    if args.pack:
        for record in args.paths:
            print(f"{record}: {'packed' if pack(record) else 'left as it is (it holds checkpoints)'}")
    elif args.slim:
        for record in args.paths:
            step = slim(record)
            print(f"{record}: the policy of checkpoint {step} alone, packed")
    elif len(args.paths) != 2:
        parser.error("give RUN and DEST (or --slim / --pack with records)")
    elif args.evaluations:
        count = ship_evaluations(*args.paths)
        print(f"wrote {args.paths[1]} (the config and {count} evaluations)")
    else:
        step = ship(*args.paths, args.checkpoint)
        print(f"wrote {args.paths[1]} (the policy of checkpoint {step})")


if __name__ == "__main__":
    main()

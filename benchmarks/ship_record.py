"""Copy a finished (or stopped) off-policy run into ``benchmarks/results`` as a small record: its
config, metrics log and evaluated gait table, and the policy of one checkpoint as
``policy.msgpack.gz`` (``atsd3_jax.agents.sd3.checkpoint``: the parameters acting needs, no
optimiser state, target networks or replay buffer): what ``load_policy`` and ``atsd3 evaluate``
read. A record cannot be resumed; the run directory can. A record is packed: ``metrics.jsonl.gz``
(``RunDir.read_metrics`` reads it) and JSON without indentation. Absolute
paths of this machine (the repository's, the home directory's) are rewritten.

    python benchmarks/ship_record.py runs/exo_hemiparetic_right benchmarks/results/patients/exo_hemiparetic_right
    python benchmarks/ship_record.py runs/gait_adjust_pace benchmarks/results/gait_adjust/v3 --checkpoint 170
    python benchmarks/ship_record.py --slim benchmarks/results/gait_adjust/v3   # an older record, in place
    python benchmarks/ship_record.py --pack benchmarks/results/comparison/runs/*  # history records, in place

The checkpoint defaults to the one ``atsd3 evaluate`` used (``eval/gait_metrics.json``'s
``run.checkpoint``, else the run's latest); the destination must not exist yet. ``--slim``
converts a record shipped before (a buffer-less orbax checkpoint in ``checkpoints/``) to
``policy.msgpack.gz``, removes the checkpoint and packs the record; the policy acts the same
(tested). ``--pack`` packs records in place; it leaves a record that holds checkpoints (a
CMA-ES run one resumes) as it is.
"""

from __future__ import annotations

import argparse
import gzip
import json
import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RECORD_FILES = ("config.json", "config.yaml", "metrics.jsonl")


def ship(run_dir: Path, dest: Path, step: int | None = None) -> int:
    """Write the record of ``run_dir`` at checkpoint ``step`` into ``dest``; returns the step."""
    if dest.exists():
        raise SystemExit(f"{dest} exists: ship a record into a new directory")
    gait = run_dir / "eval" / "gait_metrics.json"
    if not gait.is_file():
        raise SystemExit(f"{run_dir} has no eval/gait_metrics.json: run `atsd3 evaluate {run_dir}` first")
    evaluated = json.loads(gait.read_text()).get("run", {}).get("checkpoint")
    step = step if step is not None else evaluated
    learner, pool, step = _policy_items(run_dir, step)
    dest.mkdir(parents=True)
    for name in RECORD_FILES:
        shutil.copy2(run_dir / name, dest / name)
    shutil.copy2(gait, dest / "gait_metrics.json")
    _write_policy(dest, learner, pool, step)
    pack(dest)
    return step


def slim(record: Path) -> int:
    """Convert a record shipped with a buffer-less checkpoint to ``policy.msgpack.gz``, in place."""
    from atsd3_jax.training.run_dir import RunDir

    learner, pool, step = _policy_items(record, None)
    _write_policy(record, learner, pool, step)
    shutil.rmtree(RunDir.open(record).checkpoint_dir)
    pack(record)
    return step


def pack(record: Path) -> bool:
    """Pack a record in place (see the module's docstring); False for one with checkpoints."""
    if (record / "checkpoints").is_dir():
        return False
    _relative_paths(record)
    metrics = record / "metrics.jsonl"
    if metrics.is_file():
        (record / "metrics.jsonl.gz").write_bytes(gzip.compress(metrics.read_bytes(), compresslevel=9, mtime=0))
        metrics.unlink()
    for path in record.rglob("*.json"):
        path.write_text(json.dumps(json.loads(path.read_text()), separators=(",", ":")) + "\n")
    return True


def _policy_items(run_dir: Path, step: int | None):
    """(the learner state of every seed, the attention pool or None, the step) at checkpoint ``step``
    (None: the latest) of an off-policy run."""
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
    return learner, pool, step


def _write_policy(dest: Path, learner, pool, step: int) -> None:
    from atsd3_jax.agents.sd3.checkpoint import save_policy

    save_policy(dest, learner, pool)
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
    args = parser.parse_args(argv)
    if args.pack:
        for record in args.paths:
            print(f"{record}: {'packed' if pack(record) else 'left as it is (it holds checkpoints)'}")
    elif args.slim:
        for record in args.paths:
            step = slim(record)
            print(f"converted {record}: policy.msgpack.gz of checkpoint {step}, checkpoints/ removed, packed")
    elif len(args.paths) != 2:
        parser.error("give RUN and DEST (or --slim / --pack with records)")
    else:
        step = ship(*args.paths, args.checkpoint)
        print(f"wrote {args.paths[1]} (the policy of checkpoint {step})")


if __name__ == "__main__":
    main()

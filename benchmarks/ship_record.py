"""Copy a finished (or stopped) off-policy run into ``benchmarks/results`` as a small record: its
config, metrics log and evaluated gait table, and the policy of one checkpoint as
``policy.msgpack`` (``atsd3_jax.agents.sd3.checkpoint``: the parameters acting needs, no optimiser
state, target networks or replay buffer): what ``load_policy`` and ``atsd3 evaluate`` read. A
record cannot be resumed; the run directory can. Absolute paths of this machine in the copied
files are rewritten relative to the repository.

    python benchmarks/ship_record.py runs/exo_hemiparetic_right benchmarks/results/patients/exo_hemiparetic_right
    python benchmarks/ship_record.py runs/gait_adjust_pace benchmarks/results/gait_adjust/v3 --checkpoint 170
    python benchmarks/ship_record.py --slim benchmarks/results/gait_adjust/v3   # an older record, in place

The checkpoint defaults to the one ``atsd3 evaluate`` used (``eval/gait_metrics.json``'s
``run.checkpoint``, else the run's latest); the destination must not exist yet. ``--slim``
converts a record shipped before (a buffer-less orbax checkpoint in ``checkpoints/``) to
``policy.msgpack`` and removes the checkpoint; the policy acts the same (tested).
"""

from __future__ import annotations

import argparse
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
    _relative_paths(dest)
    return step


def slim(record: Path) -> int:
    """Convert a record shipped with a buffer-less checkpoint to ``policy.msgpack``, in place."""
    from atsd3_jax.run_dir import RunDir

    learner, pool, step = _policy_items(record, None)
    _write_policy(record, learner, pool, step)
    shutil.rmtree(RunDir.open(record).checkpoint_dir)
    return step


def _policy_items(run_dir: Path, step: int | None):
    """(the learner state of every seed, the attention pool or None, the step) at checkpoint ``step``
    (None: the latest) of an off-policy run."""
    from atsd3_jax.checkpoint import Checkpoints
    from atsd3_jax.run import restore_policy_items
    from atsd3_jax.run_dir import RunDir

    run = RunDir.open(run_dir)
    config = run.read_config()
    if config.agent.algorithm in ("ppo", "cmaes"):
        raise SystemExit(f"{run_dir} is a {config.agent.algorithm} run: copy it whole (its checkpoints are small)")
    source = Checkpoints(run.checkpoint_dir, create=False)
    try:
        step = source.latest() if step is None else step
        if step not in source.steps():
            raise SystemExit(f"{run_dir} has no checkpoint {step} (it has {source.steps()})")
        items = restore_policy_items(config, source, step)
    finally:
        source.close()
    return items["state"].learner, items.get("policy_pool"), step


def _write_policy(dest: Path, learner, pool, step: int) -> None:
    from atsd3_jax.agents.sd3.checkpoint import save_policy

    save_policy(dest, learner, pool)
    (dest / "policy.json").write_text(json.dumps({"checkpoint": step, "file": "policy.msgpack"}) + "\n")


def _relative_paths(dest: Path) -> None:
    """Rewrite this machine's absolute paths (the repository's, orbax's commit notes) as relative ones."""
    prefix = str(ROOT) + "/"
    for path in dest.rglob("*"):
        if path.is_file() and path.stat().st_size < 10_000_000:
            try:
                text = path.read_text()
            except UnicodeDecodeError:
                continue
            if prefix in text:
                path.write_text(text.replace(prefix, ""))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path, help="the run (with --slim: the record to convert)")
    parser.add_argument("dest", type=Path, nargs="?", help="the new record's directory")
    parser.add_argument("--checkpoint", type=int, default=None)
    parser.add_argument("--slim", action="store_true", help="convert an older record to policy.msgpack in place")
    args = parser.parse_args(argv)
    if args.slim:
        step = slim(args.run_dir)
        print(f"converted {args.run_dir}: policy.msgpack of checkpoint {step}, checkpoints/ removed")
        return
    if args.dest is None:
        parser.error("dest is required (unless --slim)")
    step = ship(args.run_dir, args.dest, args.checkpoint)
    print(f"wrote {args.dest} (the policy of checkpoint {step})")


if __name__ == "__main__":
    main()

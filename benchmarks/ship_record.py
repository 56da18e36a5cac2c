"""Copy a finished (or stopped) off-policy run into ``benchmarks/results`` as a small record: its
config, metrics log and evaluated gait table, and one checkpoint without the replay buffer (the
learner state and the attention policy pool: what ``load_policy`` and ``atsd3 evaluate`` read,
and what ``atsd3 train --resume`` continues from, refilling the buffer). Absolute paths of this
machine in the copied files are rewritten relative to the repository.

    python benchmarks/ship_record.py runs/exo_hemiparetic_right benchmarks/results/patients/exo_hemiparetic_right
    python benchmarks/ship_record.py runs/gait_adjust_pace benchmarks/results/gait_adjust/v3 --checkpoint 170

The checkpoint defaults to the one ``atsd3 evaluate`` used (``eval/gait_metrics.json``'s
``run.checkpoint``, else the run's latest); the destination must not exist yet.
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
    from atsd3_jax.checkpoint import Checkpoints
    from atsd3_jax.run import restore_policy_items
    from atsd3_jax.run_dir import RunDir

    if dest.exists():
        raise SystemExit(f"{dest} exists: ship a record into a new directory")
    run = RunDir.open(run_dir)
    config = run.read_config()
    if config.agent.algorithm in ("ppo", "cmaes"):
        raise SystemExit(f"{run_dir} is a {config.agent.algorithm} run: copy it whole (its checkpoints are small)")
    gait = run_dir / "eval" / "gait_metrics.json"
    if not gait.is_file():
        raise SystemExit(f"{run_dir} has no eval/gait_metrics.json: run `atsd3 evaluate {run_dir}` first")
    source = Checkpoints(run.checkpoint_dir, create=False)
    try:
        evaluated = json.loads(gait.read_text()).get("run", {}).get("checkpoint")
        step = step if step is not None else evaluated if evaluated is not None else source.latest()
        if step not in source.steps():
            raise SystemExit(f"{run_dir} has no checkpoint {step} (it has {source.steps()})")
        items = restore_policy_items(config, source, step)
        meta = {k: v for k, v in source.meta(step).items() if k not in ("items", "layout")}
    finally:
        source.close()
    dest.mkdir(parents=True)
    for name in RECORD_FILES:
        shutil.copy2(run_dir / name, dest / name)
    shutil.copy2(gait, dest / "gait_metrics.json")
    target = Checkpoints(dest / "checkpoints", keep=1)
    try:
        target.save(step, items, meta)
    finally:
        target.close()
    _relative_paths(dest)
    return step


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
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("dest", type=Path)
    parser.add_argument("--checkpoint", type=int, default=None)
    args = parser.parse_args(argv)
    step = ship(args.run_dir, args.dest, args.checkpoint)
    print(f"wrote {args.dest} (checkpoint {step}, no replay buffer)")


if __name__ == "__main__":
    main()

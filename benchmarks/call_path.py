"""Which of the project's files a call enters: ``evaluate_run(run_dir)`` followed through the code.

Runs ``atsd3_jax.analysis.evaluation.evaluate_run`` on a run directory (default: the shipped
gait-adjustment record, 1 episode of 0.1 s, into a temporary copy) under ``sys.setprofile`` and
records each change of the project file (``atsd3_jax/``, ``envs/``) that the Python frames run in.
Prints the distinct files entered (first entry order) and the returns to a file that had been left,
and writes ``benchmarks/results/call_path.json``. Issue 34's target: at most 8 files.

    python benchmarks/call_path.py [RUN_DIR]
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROJECT = (ROOT / "atsd3_jax", ROOT / "envs")


def _project_file(filename: str) -> str | None:
    path = Path(filename)
    if not path.is_absolute():
        return None
    for top in PROJECT:
        if path.is_relative_to(top):
            return str(path.relative_to(ROOT))
    return None


def trace(call) -> tuple[list[str], int, list[str]]:
    """(distinct project files in first-entry order, returns to a file left before, the file sequence)."""
    sequence: list[str] = []

    def profile(frame, event, arg):
        if event != "call":
            return
        name = _project_file(frame.f_code.co_filename)
        if name is not None and (not sequence or sequence[-1] != name):
            sequence.append(name)

    sys.setprofile(profile)
    try:
        call()
    finally:
        sys.setprofile(None)
    distinct = list(dict.fromkeys(sequence))
    seen: set[str] = set()
    returns = 0
    for name in sequence:
        returns += name in seen
        seen.add(name)
    return distinct, returns, sequence


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", nargs="?", type=Path, default=ROOT / "benchmarks/results/gait_adjust/v3")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "call_path.json")
    args = parser.parse_args()
    from atsd3_jax.analysis.evaluation import evaluate_run
    from atsd3_jax.training.runtime import enable_compilation_cache

    enable_compilation_cache()
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "run"
        shutil.copytree(args.run_dir, run, ignore=shutil.ignore_patterns("eval", "checkpoint_evaluations"))
        t0 = time.perf_counter()
        distinct, returns, sequence = trace(lambda: evaluate_run(run, episodes=1, seconds=0.1, log=lambda *_: None))
        wall = time.perf_counter() - t0
    package = [name for name in distinct if name.startswith("atsd3_jax")]
    print(
        f"evaluate_run({args.run_dir.name}): {len(distinct)} project files entered ({len(package)} of atsd3_jax/), "
        f"{returns} returns to a file left before, {len(sequence)} file changes ({wall:.1f} s)"
    )
    for name in distinct:
        print(f"  {name}")
    out = {"run_dir": str(args.run_dir.resolve().relative_to(ROOT)) if args.run_dir.resolve().is_relative_to(ROOT)
           else str(args.run_dir), "files": distinct, "package_files": len(package), "returns_to_a_left_file": returns,
           "file_changes": len(sequence), "date": time.strftime("%Y-%m-%d")}  # fmt: skip
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {args.out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()

"""Which of the project's files a call enters: ``evaluate_run(run_dir)`` followed through the code.

Runs ``atsd3_jax.analysis.evaluation.evaluate_run`` on a run directory (default: the shipped
gait-adjustment record, 1 episode of 0.1 s, into a temporary copy) under ``sys.setprofile`` and
records, in two ways, the project files (``atsd3_jax/``, ``envs/``) that Python frames run in:

- **the run directory's path** (issue 34's measure, target at most 8 files): the frames that are
  handed the run directory, as a path in it (``str`` or ``Path``) or as an object holding one
  (``RunDir.path``, ``Checkpoints.directory``) among their arguments;
- **every call**: each frame, whatever it is handed (the env, the networks, the config checks).

Prints the distinct files of each (first entry order) and the returns to a file that had been
left, and writes ``benchmarks/results/call_path.json``.

    python benchmarks/call_path.py [RUN_DIR]
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

from atsd3_jax.analysis.records import write_json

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


def _holds(value, run: Path) -> bool:
    """Whether ``value`` is a path in ``run`` or an object whose ``path`` / ``directory`` is."""
    candidates = [value]
    for attribute in ("path", "directory"):
        try:
            candidates.append(getattr(value, attribute, None))
        except Exception:  # a property that raises (an unbound flax module's path)
            pass
    return any(isinstance(c, (str, Path)) and str(c).startswith(str(run)) for c in candidates)


def _handed(frame, run: Path) -> bool:
    code = frame.f_code
    names = code.co_varnames[: code.co_argcount + code.co_kwonlyargcount]
    return any(_holds(frame.f_locals.get(name), run) for name in names)


def trace(call, run: Path | None = None) -> tuple[list[str], int, list[str]]:
    """(distinct project files in first-entry order, returns to a file left before, the file
    sequence) of the frames ``call`` runs; with ``run``, of those handed the run directory alone."""
    sequence: list[str] = []

    def profile(frame, event, arg):
        if event != "call":
            return
        name = _project_file(frame.f_code.co_filename)
        if name is None or (run is not None and not _handed(frame, run)):
            return
        if not sequence or sequence[-1] != name:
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
    parser.add_argument("run_dir", nargs="?", type=Path, default=ROOT / "benchmarks/results/gait_adjust/modulation")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "call_path.json")
    args = parser.parse_args()
    from atsd3_jax.analysis.evaluation import evaluate_run
    from atsd3_jax.training.runtime import enable_compilation_cache

    enable_compilation_cache()
    out = {"run_dir": str(args.run_dir.resolve().relative_to(ROOT)) if args.run_dir.resolve().is_relative_to(ROOT)
           else str(args.run_dir), "date": time.strftime("%Y-%m-%d")}  # fmt: skip
    for label, follow in (("every call", False), ("the run directory's path", True)):  # the first with its imports
        with tempfile.TemporaryDirectory() as tmp:
            run = Path(tmp) / "run"
            shutil.copytree(args.run_dir, run, ignore=shutil.ignore_patterns("eval", "checkpoint_evaluations"))
            t0 = time.perf_counter()
            distinct, returns, sequence = trace(
                lambda run=run: evaluate_run(run, episodes=1, seconds=0.1, log=lambda *_: None), run if follow else None
            )
            wall = time.perf_counter() - t0
        package = [name for name in distinct if name.startswith("atsd3_jax")]
        print(
            f"evaluate_run({args.run_dir.name}), {label}: {len(distinct)} project files entered ({len(package)} of "
            f"atsd3_jax/), {returns} returns to a file left before, {len(sequence)} file changes ({wall:.1f} s)"
        )
        for name in distinct:
            print(f"  {name}")
        out["run_dir_path" if follow else "every_call"] = {
            "files": distinct, "project_files": len(distinct), "package_files": len(package),
            "returns_to_a_left_file": returns, "file_changes": len(sequence),
        }  # fmt: skip
    write_json(args.out, out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

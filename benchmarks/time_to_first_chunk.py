"""Cold vs warm start of `atsd3 train`, `load_policy` and `atsd3 evaluate`, each a fresh process.

`atsd3 train`: seconds from launching the process to its first progress line, in a fresh run
directory. "cold" uses an empty cache directory (it fills JAX's compilation cache and the program
cache, atsd3_jax.training.program_cache); "warm, compilation cache only" runs with ATSD3_JAX_PROGRAM_CACHE=off,
so it traces and lowers every program again and only the XLA compiles come from the cache (the warm
start before the program cache); "warm" loads the exported programs too. After the first progress
line the run is stopped with SIGTERM (it saves a checkpoint and exits 143).

Then, on the cold start's run directory (its checkpoint): `load_policy` (seconds inside a fresh
process, and the whole process) and `atsd3 evaluate RUN --episodes 1 --seconds 0.01` (its start:
when it logs that its rollout program is ready and the rollout begins; and the whole command),
each first with the programs traced (stored), then with the compilation cache only, then warm.
Prints a table and writes JSON.

    python benchmarks/time_to_first_chunk.py --json benchmarks/results/time_to_first_chunk.json
    python benchmarks/time_to_first_chunk.py --config configs/smoke.yaml
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from atsd3_jax.analysis.records import write_json

ROOT = Path(__file__).resolve().parents[1]
PROGRESS = re.compile(r"^steps\s+[\d,]+ \|")


LOAD_POLICY = """
import sys, time
start = time.perf_counter()
from atsd3_jax.training.runtime import enable_compilation_cache
enable_compilation_cache(sys.argv[2])
import atsd3_jax
t0 = time.perf_counter()
atsd3_jax.load_policy(sys.argv[1])
print(f"load_policy {time.perf_counter() - t0:.3f} process {time.perf_counter() - start:.3f}")
"""


def _env(programs: bool) -> dict[str, str]:
    return {**os.environ, "PYTHONUNBUFFERED": "1", "ATSD3_JAX_PROGRAM_CACHE": "on" if programs else "off"}


def start_once(config: str | None, cache: Path, run_dir: Path, overrides: list[str], programs: bool = True) -> dict:
    argv = [sys.executable, "-m", "atsd3_jax.cli", "train", "--run-dir", str(run_dir)]
    argv += ["--compilation-cache", str(cache)]
    if config:
        argv += ["--config", config]
    start = time.perf_counter()
    proc = subprocess.Popen(
        argv + overrides,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=_env(programs),
    )
    compile_s, first_chunk_s, lines = None, None, []
    for line in proc.stdout:
        lines.append(line)
        if line.startswith("compiled in"):
            compile_s = float(line.split()[2])
        if PROGRESS.match(line):
            first_chunk_s = time.perf_counter() - start
            proc.send_signal(signal.SIGTERM)
            break
    proc.communicate(timeout=600)
    if first_chunk_s is None:
        raise RuntimeError("no progress line:\n" + "".join(lines[-30:]))
    return {"time_to_first_chunk_s": first_chunk_s, "chunk_compile_s": compile_s, "exit_code": proc.returncode}


def policy_start(run_dir: Path, cache: Path, programs: bool) -> dict:
    """``load_policy`` in a fresh process, then ``atsd3 evaluate`` of one 0.01 s episode."""
    out = subprocess.run([sys.executable, "-c", LOAD_POLICY, str(run_dir), str(cache)], cwd=ROOT,
                         capture_output=True, text=True, env=_env(programs), check=True)  # fmt: skip
    words = out.stdout.split()
    argv = [sys.executable, "-m", "atsd3_jax.cli", "evaluate", str(run_dir), "--episodes", "1", "--seconds", "0.01"]
    start = time.perf_counter()
    proc = subprocess.Popen([*argv, "--compilation-cache", str(cache)], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=_env(programs))  # fmt: skip
    rollout_start = None
    for line in proc.stdout:  # evaluate_run logs ROLLOUT_STARTS once its rollout program is ready
        if rollout_start is None and line.startswith("rolling out"):
            rollout_start = time.perf_counter() - start
    if proc.wait() != 0 or rollout_start is None:
        raise RuntimeError(f"atsd3 evaluate failed (exit {proc.returncode})")
    return {"load_policy_s": float(words[1]), "load_policy_process_s": float(words[3]),
            "evaluate_start_s": rollout_start, "evaluate_command_s": time.perf_counter() - start}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=None, help="a preset (default: the embedded default run)")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_args()
    starts = (("cold", True), ("warm, compilation cache only", False), ("warm", True))
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "cache"
        rows, policy_rows = {}, {}
        for i, (label, programs) in enumerate(starts):
            rows[label] = start_once(args.config, cache, Path(tmp) / f"run_{i}", args.overrides, programs)
            print(
                f"train {label:>30}: first progress line after {rows[label]['time_to_first_chunk_s']:6.1f} s "
                f"(chunk compile {rows[label]['chunk_compile_s']:.1f} s)",
                flush=True,
            )
        for label, programs in (("traced (stored)", True), ("warm, compilation cache only", False), ("warm", True)):
            policy_rows[label] = row = policy_start(Path(tmp) / "run_0", cache, programs)
            print(f"policy {label:>29}: load_policy {row['load_policy_s']:5.1f} s "
                  f"(process {row['load_policy_process_s']:5.1f} s), atsd3 evaluate: rollout starts "
                  f"{row['evaluate_start_s']:5.1f} s, done {row['evaluate_command_s']:5.1f} s",
                  flush=True)  # fmt: skip
    result = {
        "config": args.config or "default run",
        "overrides": args.overrides,
        "date": time.strftime("%Y-%m-%d"),
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs",
        **rows,
        "warm_over_cold": rows["warm"]["time_to_first_chunk_s"] / rows["cold"]["time_to_first_chunk_s"],
        "policy": policy_rows,
    }
    print(f"warm / cold: {result['warm_over_cold']:.2f}")
    if args.json:
        write_json(args.json, result)
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()

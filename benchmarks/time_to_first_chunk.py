"""Cold vs warm start of `atsd3 train`: seconds from launching the process to its first progress line.

Each start is a fresh process in a fresh run directory. "cold" uses an empty compilation-cache
directory, "warm" the one the cold start filled, so the difference is what JAX's persistent
compilation cache saves. After the first progress line the run is stopped with SIGTERM (it saves a
checkpoint and exits 143). Prints a table and writes JSON.

    python benchmarks/time_to_first_chunk.py --json benchmarks/results/time_to_first_chunk.json
    python benchmarks/time_to_first_chunk.py --config configs/smoke.yaml
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROGRESS = re.compile(r"^steps\s+[\d,]+ \|")


def start_once(config: str | None, cache: Path, run_dir: Path, overrides: list[str]) -> dict:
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
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=None, help="a preset (default: the embedded default run)")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "cache"
        rows = {}
        for label in ("cold", "warm"):
            rows[label] = start_once(args.config, cache, Path(tmp) / f"run_{label}", args.overrides)
            print(
                f"{label:>5}: first progress line after {rows[label]['time_to_first_chunk_s']:6.1f} s "
                f"(chunk compile {rows[label]['chunk_compile_s']:.1f} s)",
                flush=True,
            )
    result = {
        "config": args.config or "default run",
        "overrides": args.overrides,
        "date": time.strftime("%Y-%m-%d"),
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs",
        **rows,
        "warm_over_cold": rows["warm"]["time_to_first_chunk_s"] / rows["cold"]["time_to_first_chunk_s"],
    }
    print(f"warm / cold: {result['warm_over_cold']:.2f}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=1) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()

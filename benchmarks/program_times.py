"""Where a cold start's seconds go: each program's tracing, lowering and XLA compile, from jax's
``log_compiles``, for a training run of a config in this process with an empty cache directory (no
exported programs, no compilation cache). Prints a table and writes JSON.

    python benchmarks/program_times.py --config configs/smoke.yaml --json program_times_smoke.json
"""

from __future__ import annotations

import argparse
import logging
import os
import re
import sys
import tempfile
import time
from pathlib import Path

from atsd3_jax.analysis.records import write_json

ROOT = Path(__file__).resolve().parents[1]
FINISHED = re.compile(r"Finished (tracing|jaxpr to MLIR|XLA compilation)\S* (.*?) ?in ([\d.]+) sec")
MIN_S = 0.5  # smaller entries (the host's small helpers) are left out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=ROOT / "configs" / "smoke.yaml")
    parser.add_argument("--json", type=Path, help="write the rows here")
    parser.add_argument("overrides", nargs="*", help="dotted overrides, as `atsd3 train`'s (key=YAML value)")
    args = parser.parse_args()
    os.environ["ATSD3_JAX_CACHE"] = tempfile.mkdtemp()  # before anything reads it: a cold start
    import jax
    import yaml

    from atsd3_jax.config import load_config
    from atsd3_jax.training.run import start_run

    rows: list[dict] = []

    class Collect(logging.Handler):
        def emit(self, record):
            found = FINISHED.search(record.getMessage())
            if found and float(found.group(3)) >= MIN_S:
                rows.append({"stage": found.group(1), "what": found.group(2)[:80], "s": float(found.group(3))})

    jax.config.update("jax_log_compiles", True)
    logging.getLogger("jax").addHandler(Collect())
    overrides = {k: yaml.safe_load(v) for k, v in (o.split("=", 1) for o in args.overrides)}
    config = load_config(args.config, overrides)
    start = time.perf_counter()
    start_run(config, Path(tempfile.mkdtemp()) / "run")
    total = time.perf_counter() - start
    print(f"\n{'stage':<16} {'s':>7}  program (in order)")
    for r in rows:
        print(f"{r['stage']:<16} {r['s']:7.1f}  {r['what']}")
    sums: dict[str, float] = {}
    for r in rows:
        sums[r["stage"]] = round(sums.get(r["stage"], 0.0) + r["s"], 1)
    print(f"sums: {sums}; the whole run {total:.1f} s")
    if args.json:
        record = {"config": args.config.name, "overrides": overrides, "python": sys.version.split()[0], "rows": rows,
                  "sums": sums, "total_s": round(total, 1)}  # fmt: skip
        write_json(args.json, record)


if __name__ == "__main__":
    main()

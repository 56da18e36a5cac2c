"""XLA CPU compile flags against compile time: a lever for the suite's cold time (issue 34).

Each setting runs in a fresh process with the persistent compilation cache off: it compiles the
leg's env (the 3-D L2M2019 env, 4 envs) reset, then a ``lax.scan`` of 20 batched steps, and runs
the scan twice. Per setting and repeat it prints the scan's compile time, its run time and the sum
of its rewards (equal sums: the same arithmetic as far as 7 digits show). Writes
``benchmarks/results/compile_flags.json``.

    python benchmarks/compile_flags.py [--repeats 2]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from atsd3_jax.analysis.records import write_json

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = ("", "--xla_backend_optimization_level=1", "--xla_backend_optimization_level=0",
            "--xla_llvm_disable_expensive_passes=true")  # fmt: skip


def _one() -> dict:
    import jax
    import jax.numpy as jnp

    import envs

    env = envs.load("l2m2019", config=envs.get_default_config("l2m2019"))
    batch = 4
    t0 = time.perf_counter()
    state = jax.block_until_ready(jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), batch)))
    reset_s = time.perf_counter() - t0
    action = jnp.full((batch, env.action_size), 0.05)

    def roll(state):
        def body(s, _):
            s = jax.vmap(env.step)(s, action)
            return s, s.reward

        return jax.lax.scan(body, state, None, length=20)

    t0 = time.perf_counter()
    compiled = jax.jit(roll).lower(state).compile()
    compile_s = time.perf_counter() - t0
    runs = []
    for _ in range(2):
        t0 = time.perf_counter()
        out = jax.block_until_ready(compiled(state))
        runs.append(time.perf_counter() - t0)
    return {"reset_compile_and_run_s": reset_s, "scan_compile_s": compile_s, "scan_run_s": runs,
            "reward_sum": float(out[1].sum())}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(_one()))
        return
    rows = []
    for repeat in range(args.repeats):
        for flags in SETTINGS:
            env = {**os.environ, "XLA_FLAGS": flags, "JAX_PLATFORMS": "cpu", "JAX_ENABLE_COMPILATION_CACHE": "false"}
            done = subprocess.run([sys.executable, __file__, "--child"], env=env, capture_output=True, text=True,
                                  check=True)  # fmt: skip
            row = {"xla_flags": flags or "(none)", "repeat": repeat, **json.loads(done.stdout.strip().splitlines()[-1])}
            rows.append(row)
            print(
                f"{row['xla_flags']:45s} repeat {repeat}: compile {row['scan_compile_s']:5.1f} s, "
                f"run {row['scan_run_s'][1]:.3f} s, reward sum {row['reward_sum']:.6f}",
                flush=True,
            )
    out = {"rows": rows, "date": time.strftime("%Y-%m-%d"), "command": "python benchmarks/compile_flags.py"}
    path = ROOT / "benchmarks" / "results" / "compile_flags.json"
    write_json(path, out)
    print(f"wrote {path.relative_to(ROOT)}")


if __name__ == "__main__":
    main()

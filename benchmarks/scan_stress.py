"""Stress test for the XLA:CPU hang: many fresh processes each running jit(scan(vmap(step))).

Each run is a new Python process that builds the leg physics, compiles a ``lax.scan`` over
``--steps`` control steps (10 physics steps of 1 ms each) of the batch-vmapped step at batch B,
runs it once and reports. The parent gives every run ``--timeout`` seconds (the worker also has
its own watchdog) and counts hangs. The worker also lists the custom calls in the compiled
program: jaxlib 0.10.2's deadlock lives in the LAPACK Cholesky kernel (``lapack_spotrf_ffi``),
which the sparse-Jacobian leg model does not contain.

    python benchmarks/scan_stress.py --runs 30 --batches 256 1024 --json benchmarks/results/scan_stress.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

from atsd3_jax.analysis.records import write_json

ROOT = Path(__file__).resolve().parents[1]


def worker(batch: int, steps: int, devices: int, watchdog_s: float) -> None:
    from atsd3_jax.training.runtime import enable_compilation_cache, set_host_device_count

    if devices > 1:
        set_host_device_count(devices)
    import jax
    import jax.numpy as jnp

    from atsd3_jax.training.watchdog import Watchdog
    from envs import coordinates_to_qpos, load_mj_model
    from envs.physics import LegPhysics

    enable_compilation_cache()
    with Watchdog(watchdog_s) as wd:
        mj_model = load_mj_model()
        physics = LegPhysics(mj_model)
        state = jax.jit(physics.init)(coordinates_to_qpos(mj_model, {}))
        states = jax.tree.map(lambda x: jnp.broadcast_to(x, (batch, *x.shape)), state)
        excitation = jnp.full((batch, mj_model.nu), 0.05)
        if devices > 1:
            from jax.sharding import NamedSharding, PartitionSpec

            mesh = jax.make_mesh((devices,), ("batch",), axis_types=(jax.sharding.AxisType.Auto,))
            states, excitation = jax.device_put((states, excitation), NamedSharding(mesh, PartitionSpec("batch")))

        def rollout(s, e):
            def body(s, _):
                return jax.vmap(lambda s, e: physics.step(s, e, 10))(s, e), None

            return jax.lax.scan(body, s, None, length=steps)[0]

        wd.beat("compiling")
        t0 = time.perf_counter()
        compiled = jax.jit(rollout).lower(states, excitation).compile()
        compile_s = time.perf_counter() - t0
        calls = sorted(set(re.findall(r'custom_call_target="([^"]+)"', compiled.as_text())))
        wd.beat("running the scan")
        t0 = time.perf_counter()
        out = jax.block_until_ready(compiled(states, excitation))
        run_s = time.perf_counter() - t0
        finite = bool(jnp.all(jnp.isfinite(out.data.qpos)))
    print(
        "RESULT "
        + json.dumps(
            {
                "batch": batch,
                "steps": steps,
                "compile_s": compile_s,
                "run_s": run_s,
                "control_steps_per_s": batch * steps / run_s,
                "custom_calls": calls,
                "finite": finite,
            }
        ),
        flush=True,
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=30)
    parser.add_argument("--batches", type=int, nargs="+", default=[256, 1024])
    parser.add_argument("--steps", type=int, default=100, help="control steps (10 physics steps each) per scan")
    parser.add_argument("--devices", type=int, default=1, help="XLA host devices to shard the batch over")
    parser.add_argument("--timeout", type=float, default=300.0, help="seconds per run before it counts as a hang")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--batch", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args.batch, args.steps, args.devices, watchdog_s=args.timeout)
        return 0

    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    results = {}
    for batch in args.batches:
        runs = []
        for i in range(args.runs):
            cmd = [sys.executable, __file__, "--worker", "--batch", str(batch), "--steps", str(args.steps),
                   "--devices", str(args.devices), "--timeout", str(args.timeout)]  # fmt: skip
            t0 = time.perf_counter()
            try:
                proc = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout + 30, env=env)
                rc, text = proc.returncode, proc.stdout + proc.stderr
            except subprocess.TimeoutExpired as e:
                rc, text = "timeout", (e.stdout or b"").decode() if isinstance(e.stdout, bytes) else (e.stdout or "")
            wall = time.perf_counter() - t0
            line = next((ln for ln in text.splitlines() if ln.startswith("RESULT ")), None)
            rec = {"run": i, "rc": rc, "wall_s": wall, "hang": rc in ("timeout", 124)}
            if line:
                rec.update(json.loads(line[len("RESULT ") :]))
            elif not rec["hang"]:
                rec["error"] = text[-2000:]
            runs.append(rec)
            status = "HANG" if rec["hang"] else ("ok" if line else f"FAILED rc={rc}")
            speed = f"{rec['control_steps_per_s']:8.0f} ctrl steps/s" if line else ""
            print(f"B={batch:5d} run {i + 1:3d}/{args.runs}: {status:6s} {wall:6.1f} s {speed}", flush=True)
        ok = [r for r in runs if "control_steps_per_s" in r]
        results[str(batch)] = {
            "runs": len(runs),
            "hangs": sum(r["hang"] for r in runs),
            "failures": sum(1 for r in runs if not r["hang"] and "control_steps_per_s" not in r),
            "median_control_steps_per_s": statistics.median(r["control_steps_per_s"] for r in ok) if ok else None,
            "median_run_s": statistics.median(r["run_s"] for r in ok) if ok else None,
            "custom_calls": sorted({c for r in ok for c in r["custom_calls"]}),
            "all_finite": all(r["finite"] for r in ok),
            "detail": runs,
        }
    print("\n| batch | runs | hangs | failures | median control steps/s | custom calls in the graph |")
    print("|---:|---:|---:|---:|---:|---|")
    for b, r in results.items():
        speed = f"{r['median_control_steps_per_s']:.0f}" if r["median_control_steps_per_s"] else "-"
        calls = ", ".join(r["custom_calls"]) or "none"
        print(f"| {b} | {r['runs']} | {r['hangs']} | {r['failures']} | {speed} | {calls} |")
    if args.json:
        import jax
        import jaxlib

        args.json.parent.mkdir(parents=True, exist_ok=True)
        meta = {
            "date": time.strftime("%Y-%m-%d"),
            "machine": f"{platform.machine()}, {os.cpu_count()} cores",
            "jax": jax.__version__,
            "jaxlib": jaxlib.__version__,
            "steps": args.steps,
            "devices": args.devices,
            "timeout_s": args.timeout,
        }
        write_json(args.json, {"meta": meta, "results": results})
    return 1 if any(r["hangs"] or r["failures"] for r in results.values()) else 0


if __name__ == "__main__":
    sys.exit(main())

"""Throughput of the batched L2M2019 env: control steps (0.01 s) per second, as training runs it.

The wrapped env (auto-reset, NaN guard) steps inside one jit-compiled ``lax.scan`` of
``--steps`` control steps with uniform random excitations, at each batch size; the batch is
sharded over ``--devices`` XLA host devices (default: one per CPU core, the fastest here). In the
same run, native MuJoCo (C library + the NumPy force laws, one process) steps the same model as a
baseline: physics only, no observation or reward, so it is an upper bound for a native env.

    python benchmarks/env_speed.py --batch 256 --json benchmarks/results/env_speed.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=256, help="batch size written to --json")
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 64, 256, 1024], help="batch sizes in the table")
    parser.add_argument("--steps", type=int, default=50, help="control steps per compiled scan")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--devices", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--native-steps", type=int, default=300)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()

    sys.path.insert(0, str(ROOT))
    from atsd3_jax.analysis.records import write_json
    from atsd3_jax.training.runtime import start_jax

    jax = start_jax(args.devices)
    import numpy as np
    from jax.sharding import NamedSharding, PartitionSpec

    import envs
    from envs import coordinates_to_qpos
    from envs.physics import NativeLegPhysics
    from envs.wrappers import wrap_for_training

    env = wrap_for_training(envs.load("l2m2019"))
    devices = min(args.devices, len(jax.devices()))
    mesh = jax.make_mesh((devices,), ("batch",), axis_types=(jax.sharding.AxisType.Auto,))

    def measure(batch: int) -> dict:
        n_dev = devices if batch % devices == 0 else 1
        shard = NamedSharding(mesh, PartitionSpec("batch")) if n_dev > 1 else None
        state = jax.jit(env.reset)(jax.random.split(jax.random.PRNGKey(0), batch))
        if shard is not None:
            state = jax.device_put(state, shard)

        def rollout(state, key):
            def body(carry, _):
                s, k = carry
                k, sub = jax.random.split(k)
                a = jax.random.uniform(sub, (batch, env.action_size))
                if shard is not None:
                    a = jax.lax.with_sharding_constraint(a, shard)
                s = env.step(s, a)
                return (s, k), s.reward.mean()

            (state, _), rewards = jax.lax.scan(body, (state, key), None, length=args.steps)
            return state, rewards

        t0 = time.perf_counter()
        fn = jax.jit(rollout, out_shardings=(shard, None) if shard is not None else None)
        compiled = fn.lower(state, jax.random.PRNGKey(1)).compile()
        compile_s = time.perf_counter() - t0
        state, _ = jax.block_until_ready(compiled(state, jax.random.PRNGKey(1)))
        best = np.inf
        for r in range(args.repeats):
            t0 = time.perf_counter()
            state, rewards = jax.block_until_ready(compiled(state, jax.random.PRNGKey(2 + r)))
            best = min(best, time.perf_counter() - t0)
        assert np.all(np.isfinite(np.asarray(rewards)))
        return {"batch": batch, "devices": n_dev, "mjx_env_steps_per_s": batch * args.steps / best,
                "compile_s": compile_s}  # fmt: skip

    m = env.mj_model
    native = NativeLegPhysics(m)
    native.reset(coordinates_to_qpos(m, {}))
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for _ in range(args.native_steps):
        native.step(rng.uniform(0, 1, m.nu), env.n_substeps)
        if native.data.qpos[1] < 0.6:
            native.reset(coordinates_to_qpos(m, {}))
    native_rate = args.native_steps / (time.perf_counter() - t0)

    batches = sorted(set(args.batches) | {args.batch})
    rows = []
    for b in batches:
        row = measure(b)
        row["native_env_steps_per_s"] = native_rate
        rows.append(row)
        print(json.dumps(row), flush=True)
    print(f"\nL2M2019 env, {args.steps}-step scans, {devices} host device(s); native: 1 process, physics only")
    print("| batch | devices | MJX control steps/s | compile s | native control steps/s | MJX / native |")
    print("|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        mjx_rate, native_rate = r["mjx_env_steps_per_s"], r["native_env_steps_per_s"]
        print(f"| {r['batch']} | {r['devices']} | {mjx_rate:.0f} | {r['compile_s']:.1f} | {native_rate:.0f} | "
              f"{mjx_rate / native_rate:.1f} |")  # fmt: skip
    if args.json:
        chosen = next(r for r in rows if r["batch"] == args.batch)
        out = {
            "mjx_env_steps_per_s": chosen["mjx_env_steps_per_s"],
            "native_env_steps_per_s": chosen["native_env_steps_per_s"],
            "batch": args.batch,
            "table": rows,
            "date": time.strftime("%Y-%m-%d"),
            "machine": f"{platform.machine()}, {os.cpu_count()} cores",
            "jax": jax.__version__,
        }
        args.json.parent.mkdir(parents=True, exist_ok=True)
        write_json(args.json, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())

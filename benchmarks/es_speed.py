"""Cost of the CMA-ES loop over the raw batched env rollout, at the same batch and length.

In one process, on the env of a reflex preset (``--config``), three jit-compiled programs of
``population x episodes`` envs and ``--seconds`` of control steps, each timed best of ``--repeats``:
- ``env``: the wrapped env as ``benchmarks/env_speed.py`` runs it (auto-reset, NaN guard), uniform
  random excitations, one ``lax.scan``;
- ``reflex``: the same envs driven by the reflex controller (``atsd3_jax.agents.cmaes.es.rollout_stats``, the
  fitness statistics accumulated);
- ``generation``: a whole CMA-ES generation (``ReflexES.generation``: ask, that rollout, tell).
The target (issue 13): a generation costs at most 1.2x the ``env`` rollout.

    python benchmarks/es_speed.py --config configs/reflex_3d.yaml --json benchmarks/results/es_speed.json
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


def best_time(fn, repeats: int) -> float:
    import jax

    jax.block_until_ready(fn(0))
    times = []
    for r in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(r + 1))
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=ROOT / "configs" / "reflex_3d.yaml")
    parser.add_argument("--seconds", type=float, default=10.0, help="episode length (es.episode_seconds)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--devices", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("overrides", nargs="*", help="config overrides key=value (e.g. es.population=32)")
    args = parser.parse_args()

    sys.path.insert(0, str(ROOT))
    from atsd3_jax.analysis.records import write_json
    from atsd3_jax.training.runtime import start_jax

    jax = start_jax(args.devices)
    import jax.numpy as jnp

    from atsd3_jax.agents.cmaes.es import ReflexES
    from atsd3_jax.cli import parse_overrides
    from atsd3_jax.config import load_config
    from atsd3_jax.training.sharding import split_axis
    from envs.wrappers import wrap_for_training

    overrides = {**parse_overrides(args.overrides), "es.episode_seconds": args.seconds}
    config = load_config(args.config, overrides)
    es = ReflexES(config)
    batch, steps = es.batch_size, es.steps
    shard = split_axis(es.mesh, 0, 2)
    wrapped = wrap_for_training(es.env)

    @jax.jit
    def env_rollout(key):
        state = wrapped.reset(jax.random.split(key, batch))

        def body(carry, _):
            s, k = carry
            k, sub = jax.random.split(k)
            a = jax.lax.with_sharding_constraint(jax.random.uniform(sub, (batch, wrapped.action_size)), shard)
            s = wrapped.step(s, a)
            return (s, k), s.reward.mean()

        return jax.lax.scan(body, (state, key), None, length=steps)[1]

    params = jnp.broadcast_to(es.start, (config.es.population, len(es.start)))
    reflex_rollout = jax.jit(
        lambda key: es.evaluate(params, jax.random.split(key, config.es.episodes))["return"]
    )  # fmt: skip
    state = {"es": es.init(0)}

    def generation(_):
        state["es"], metrics = es.generation(state["es"])
        return metrics

    rows = {}
    for name, fn in (("env", lambda r: env_rollout(jax.random.PRNGKey(r))),
                     ("reflex", lambda r: reflex_rollout(jax.random.PRNGKey(r))),
                     ("generation", generation)):  # fmt: skip
        t0 = time.perf_counter()
        fn(0)
        first = time.perf_counter() - t0
        seconds = best_time(fn, args.repeats)
        rows[name] = {"seconds": seconds, "env_steps_per_s": batch * steps / seconds, "first_call_s": first}
        print(json.dumps({name: rows[name]}), flush=True)
    ratio = rows["generation"]["seconds"] / rows["env"]["seconds"]
    print(f"\n{config.env.model} leg, {batch} envs ({config.es.population} x {config.es.episodes}) x {steps} steps, "
          f"{es.mesh.size} host device(s)")  # fmt: skip
    print("| program | s per call | env steps/s | first call s (compile) | / env |")
    print("|---|---:|---:|---:|---:|")
    for name, r in rows.items():
        print(f"| {name} | {r['seconds']:.2f} | {r['env_steps_per_s']:.0f} | {r['first_call_s']:.1f} | "
              f"{r['seconds'] / rows['env']['seconds']:.2f} |")  # fmt: skip
    print(f"generation / env rollout: {ratio:.2f} (target <= 1.20)")
    if args.json:
        out = {"generation_over_env": ratio, "batch": batch, "steps": steps, "model": config.env.model,
               "devices": es.mesh.size, "rows": rows, "config": str(args.config.name), "overrides": args.overrides,
               "date": time.strftime("%Y-%m-%d"), "machine": f"{platform.machine()}, {os.cpu_count()} cores",
               "jax": jax.__version__}  # fmt: skip
        args.json.parent.mkdir(parents=True, exist_ok=True)
        write_json(args.json, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())

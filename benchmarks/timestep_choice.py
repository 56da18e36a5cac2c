"""Physics time step: fidelity to OpenSim, stability and MJX speed for several step sizes.

For each step size: the mean OpenSim-replay ratio (joint-angle RMSE / frozen-pose RMSE over
0.5 s, native MuJoCo, float64), whether 3 s of random excitation stay finite, and (``--speed``)
MJX control steps per second at batch ``--batch`` (a jit-compiled scan of 20 control steps).

    python benchmarks/timestep_choice.py --speed --json benchmarks/results/timestep_choice.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from atsd3_jax.analysis.records import write_json


def random_excitation_stays_finite(mj_model, seconds: float = 3.0) -> bool:
    from envs import coordinates_to_qpos
    from envs.physics import NativeLegPhysics

    physics = NativeLegPhysics(mj_model)
    physics.reset(coordinates_to_qpos(mj_model, {}))
    rng = np.random.default_rng(0)
    n_sub = round(0.01 / physics.sim_dt)
    for _ in range(round(seconds / 0.01)):
        physics.step(rng.uniform(0, 1, mj_model.nu), n_sub)
        if not np.all(np.isfinite(physics.data.qpos)) or np.abs(physics.data.qvel).max() > 1e3:
            return False
    return True


def mjx_speed(mj_model, batch: int, steps: int = 20, repeats: int = 3) -> float:
    import jax
    import jax.numpy as jnp

    from envs import coordinates_to_qpos
    from envs.physics import LegPhysics

    physics = LegPhysics(mj_model)
    n_sub = round(0.01 / physics.sim_dt)
    state = jax.jit(physics.init)(coordinates_to_qpos(mj_model, {}))
    states = jax.tree.map(lambda x: jnp.broadcast_to(x, (batch, *x.shape)), state)
    excitation = jnp.full((batch, mj_model.nu), 0.05)

    def rollout(s):
        def body(s, _):
            return jax.vmap(lambda s: physics.step(s, excitation[0], n_sub))(s), None

        return jax.lax.scan(body, s, None, length=steps)[0]

    compiled = jax.jit(rollout).lower(states).compile()
    jax.block_until_ready(compiled(states))
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(states))
        best = min(best, time.perf_counter() - t0)
    return batch * steps / best


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=float, nargs="+", default=[0.0005, 0.001, 0.002, 0.0025])
    parser.add_argument("--speed", action="store_true", help="also time MJX at each step size")
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()

    from atsd3_jax.training.runtime import enable_compilation_cache
    from envs import load_mj_model
    from envs.model import fidelity

    enable_compilation_cache()
    rows = []
    for dt in args.timesteps:
        m = load_mj_model()
        m.opt.timestep = dt
        coords, grf = fidelity.replay_all_native(m)
        replay = fidelity.replay_errors(coords, grf=grf)
        row = {
            "timestep_s": dt,
            "mean_replay_ratio": float(np.mean([r["ratio"] for r in replay.values()])),
            "per_pattern_ratio": {k: r["ratio"] for k, r in replay.items()},
            "mean_vertical_grf_rmse_bw": float(np.mean([r["vertical_grf_rmse_bw"] for r in replay.values()])),
            "random_excitation_finite_3s": random_excitation_stays_finite(m),
        }
        if args.speed:
            row["mjx_control_steps_per_s"] = mjx_speed(m, args.batch)
        rows.append(row)
        print(json.dumps(row), flush=True)
    print("\n| physics step | mean replay ratio | mean vertical GRF RMSE | 3 s random excitation finite |"
          + (f" MJX control steps/s (B={args.batch}) |" if args.speed else ""))  # fmt: skip
    print("|---:|---:|---:|---|" + ("---:|" if args.speed else ""))
    for r in rows:
        speed = f" {r['mjx_control_steps_per_s']:.0f} |" if args.speed else ""
        grf = r["mean_vertical_grf_rmse_bw"]
        finite = r["random_excitation_finite_3s"]
        print(f"| {1000 * r['timestep_s']:.1f} ms | {r['mean_replay_ratio']:.3f} | {grf:.3f} BW | {finite} |{speed}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        write_json(args.json, {"date": time.strftime("%Y-%m-%d"), "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

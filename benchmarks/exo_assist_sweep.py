"""How far a base assistance alone carries a patient: survival and speed of the reflex walker with
the exoskeleton's torque = gain x the moment the lost strength would add
(``env.exo.strength_assist_gain``), or with ``--base moment`` gain x the muscles' own moment
(``env.exo.moment_assist_gain``, proportional myoelectric control), no learned command, for a
sweep of gains.

An exo config (``configs/exo_*.yaml``) gives the patient, the exoskeleton and the reflex walker;
every episode runs the deterministic closed loop (its reset noise, fixed seeds). Gain 0 is the
patient wearing the exoskeleton unpowered. Reports the metabolic proxy per control step (mean over
the steps alive) too: ``--config configs/exo_hip_healthy.yaml --gains 0`` is the healthy walker
in the unpowered hip exoskeleton, and the step-length symmetry index (``atsd3_jax.analysis.gait``'s
analysis of the same rollout). Prints a table and writes JSON.

    python benchmarks/exo_assist_sweep.py --json benchmarks/results/patients/assist_sweep_weak_plantarflexors.json
    python benchmarks/exo_assist_sweep.py --config configs/exo_hemiparetic_right.yaml --gains 0 0.8
    python benchmarks/exo_assist_sweep.py --config configs/exo_hip_healthy.yaml --base moment --gains 0 0.2 0.4
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from atsd3_jax.analysis.records import write_json

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=str(ROOT / "configs" / "exo_weak_plantarflexors.yaml"))
    parser.add_argument("--gains", type=float, nargs="+", default=[0.0, 0.6, 0.8, 1.0, 1.2])
    parser.add_argument("--base", choices=("strength", "moment"), default="strength",
                        help="which base the gains scale: strength_assist_gain or moment_assist_gain")  # fmt: skip
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()

    from atsd3_jax.agents.residual import policy_env
    from atsd3_jax.analysis.evaluation import analyse_record
    from atsd3_jax.config import load_config

    steps = round(args.seconds / 0.01)
    rows = []
    shown = Path(args.config).resolve()
    shown = shown.relative_to(ROOT) if shown.is_relative_to(ROOT) else shown
    gain_key = f"env.exo.{args.base}_assist_gain"
    print(f"{shown}: {args.episodes} episodes x {args.seconds:g} s per gain of {gain_key}")
    print(
        f"{'gain':>6} {'survival (s)':>13} {'min':>6} {'walk 10 s':>10} {'speed (m/s)':>12} {'metabolic':>10} "
        f"{'step SI':>8}  mean |torque| (N m)"
    )
    for gain in args.gains:
        config = load_config(args.config, {gain_key: gain})
        env = policy_env(config)
        if not env.unwrapped.config.exo.enabled:
            raise SystemExit(f"{args.config} has no exoskeleton (env.exo)")
        dt, zero = env.dt, jnp.zeros(env.action_size)

        def episode(key, env=env, zero=zero):
            state = env.reset(key)

            def body(carry, _):
                state, alive = carry
                state = env.step(state, zero)
                record = env.unwrapped.gait_record(state)
                alive = alive & ~record["fallen"]
                return (state, alive), (jnp.abs(state.info["exo_torque"]), {**record, "alive": alive})

            x0 = env.unwrapped.gait_record(state)["pelvis_xy"][0]
            _, (torque, record) = jax.lax.scan(body, (state, jnp.ones((), bool)), None, length=steps)
            alive, x, metabolic = record["alive"], record["pelvis_xy"][:, 0], record["metabolic"]
            n = alive.sum()
            travel = x[jnp.maximum(n - 1, 0)] - x0  # pelvis travel up to the last step alive
            per_step = jnp.maximum(n, 1)
            return n, (torque * alive[:, None]).sum(0) / per_step, travel, (metabolic * alive).sum() / per_step, record

        start = time.perf_counter()
        keys = jax.random.split(jax.random.PRNGKey(0), args.episodes)
        alive, torque, x, metabolic, record = jax.device_get(jax.jit(jax.vmap(episode))(keys))
        record = {k: np.swapaxes(v, 0, 1) for k, v in record.items()}  # [T, B, ...]
        basics = analyse_record(record, dt, "free").basics
        survival = alive * dt
        names = env.unwrapped.exo.names
        row = {
            "gain": gain, "survival_s_mean": float(survival.mean()), "survival_s_min": float(survival.min()),
            "walk_full": int((alive == steps).sum()), "episodes": args.episodes,
            "speed_mps": float(x.sum() / max(survival.sum(), dt)),
            "metabolic_per_step": float((metabolic * alive).sum() / max(alive.sum(), 1)),
            "step_length_symmetry_index": basics["step_length_symmetry_index"],
            "torque_abs_mean_nm": {n: round(float(v), 2) for n, v in zip(names, torque.mean(0), strict=True)},
            "wall_s": time.perf_counter() - start,
        }  # fmt: skip
        rows.append(row)
        si = "-" if basics["step_length_symmetry_index"] is None else f"{basics['step_length_symmetry_index']:.1%}"
        print(f"{gain:6.2f} {row['survival_s_mean']:13.2f} {row['survival_s_min']:6.2f} {row['walk_full']:>5} / "
              f"{args.episodes:<3} {row['speed_mps']:12.2f} {row['metabolic_per_step']:10.4f} {si:>8}  "
              f"{row['torque_abs_mean_nm']}")  # fmt: skip
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        out = {"config": str(shown), "gain_key": gain_key, "seconds": args.seconds, "episodes": args.episodes,
               "rows": rows}  # fmt: skip
        write_json(args.json, out)
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()

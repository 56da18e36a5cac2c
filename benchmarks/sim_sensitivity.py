"""How much a reflex walker's survival here depends on each part of the model (issue 31 section 3).

The shipped walkers all walk fewer episodes in OpenSim than here from the same starts (planar 5 of
8 against 8 of 8, the 3-D walker 5 of 8 against 7 of 8). This script asks which part of this sim
a walker leans on: it rolls one reflex parameter set (``--params``, ``--controller``, ``--model``)
over ``--episodes`` perturbed episodes (osim-rl's example pose, 0.02 rad of noise on the initial
joint angles, difficulty 0, both controller quirks fixed) under the unchanged model and under each
of a list of small changes, one at a time, each in a process of its own:

- muscle strength (every Fmax) x 0.9 and x 1.1 (``env.patient.strength``);
- activation and deactivation time constants x 0.8 and x 1.25 (``env.patient.activation_time_scale``);
- one control step (10 ms) of excitation delay (``env.patient.excitation_delay``);
- the physics step at 0.5 and 0.25 ms (``env.sim_dt``: 20 and 40 physics steps per control step);
- the feet's friction transition velocity at 0.05 and 0.2 m/s (osim-rl's 0.1; a what-if).

A part whose small change costs many episodes is one the walker's margin depends on, and a place
where a difference between the two sims would show. Prints a table and writes ``--json``
(default ``benchmarks/results/sim_sensitivity.json``).

    python benchmarks/sim_sensitivity.py --params benchmarks/results/reflex/walk3d_stage2/params_best.txt \\
        --controller 3d_yaw --episodes 32
    python benchmarks/sim_sensitivity.py --params params_2D_pace --controller 2d --model planar \\
        --json benchmarks/results/sim_sensitivity_planar.json
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from atsd3_jax.analysis.records import write_json

ROOT = Path(__file__).resolve().parents[1]

# name -> (config overrides, a model-file what-if: (field, value) or None, what it changes)
CONDITIONS: dict[str, tuple[dict, tuple[str, float] | None, str]] = {
    "model": ({}, None, "the model as shipped"),
    "strength_0.9": ({"env.patient.strength": ["all=0.9"]}, None, "every muscle's Fmax x 0.9"),
    "strength_1.1": ({"env.patient.strength": ["all=1.1"]}, None, "every muscle's Fmax x 1.1"),
    "activation_0.8": ({"env.patient.activation_time_scale": ["all=0.8"]}, None,
                       "activation / deactivation time constants x 0.8"),
    "activation_1.25": ({"env.patient.activation_time_scale": ["all=1.25"]}, None,
                        "activation / deactivation time constants x 1.25"),
    "delay_10ms": ({"env.patient.excitation_delay": ["all=1"]}, None, "excitations 10 ms late"),
    "timestep_0.5ms": ({"env.sim_dt": 0.0005}, None, "physics step 0.5 ms, not 1 ms"),
    "timestep_0.25ms": ({"env.sim_dt": 0.00025}, None, "physics step 0.25 ms, not 1 ms"),
    "friction_v_0.05": ({}, ("transition_velocity", 0.05), "friction transition velocity 0.05 m/s, not 0.1"),
    "friction_v_0.2": ({}, ("transition_velocity", 0.2), "friction transition velocity 0.2 m/s, not 0.1"),
}  # fmt: skip


def run_condition(args: argparse.Namespace, name: str) -> dict:
    """One condition's rollout in this process: survival, falls, speed."""
    from atsd3_jax.training.runtime import enable_compilation_cache

    enable_compilation_cache()
    overrides, what_if, _ = CONDITIONS[name]
    if what_if is not None:  # the feet's friction transition velocity: yaw_diagnosis's what-if
        from yaw_diagnosis import _set_transition_velocity

        _set_transition_velocity(what_if[1])
    import numpy as np

    from atsd3_jax.agents import reflex
    from atsd3_jax.agents.cmaes.checkpoint import reflex_policy
    from atsd3_jax.analysis.evaluation import gait_env, record_rollout
    from atsd3_jax.config import OSIM_RL_INIT_POSE, make_config

    config = make_config({
        "agent.algorithm": "cmaes", "env.model": args.model, "env.difficulty": 0, "env.gait_reward": False,
        "env.init_pose": list(OSIM_RL_INIT_POSE), "env.init_qpos_noise": 0.02,
        "es.controller": args.controller, "es.fix_quirks": True, "es.init_params": args.params, **overrides,
    })  # fmt: skip
    policy = reflex_policy(config, reflex.load_params(args.params))
    env = gait_env(policy)
    start = time.perf_counter()
    record = record_rollout(policy, args.episodes, args.seconds)
    wall = time.perf_counter() - start
    alive = record["alive"] > 0  # [T, B]
    steps = alive.sum(axis=0)
    survival = steps * env.dt
    walked = steps == alive.shape[0]
    x = record["pelvis_xy"][..., 0]  # [T, B], m forward
    distance = x[np.maximum(steps - 1, 0), np.arange(x.shape[1])] - x[0]
    return {
        "condition": name,
        "walked": int(walked.sum()),
        "episodes": int(alive.shape[1]),
        "survival_s_mean": float(survival.mean()),
        "survival_s": [round(float(s), 2) for s in survival],
        "speed_walked_mps": float(np.mean(distance[walked] / (steps[walked] * env.dt))) if walked.any() else None,
        "rollout_wall_s": wall,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--params", default="params_2D_pace", help="a shipped reflex parameter set or a file")
    parser.add_argument("--controller", default="2d", choices=("2d", "3d", "3d_steer", "3d_yaw", "3d_phase"))
    parser.add_argument("--model", default=None, choices=("planar", "3d"),
                        help="the leg (default: planar for the 2d controller, else 3d)")  # fmt: skip
    parser.add_argument("--episodes", type=int, default=32)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--only", nargs="*", choices=list(CONDITIONS), help="these conditions only")
    parser.add_argument("--json", type=Path, default=ROOT / "benchmarks" / "results" / "sim_sensitivity.json")
    parser.add_argument("--condition", choices=list(CONDITIONS), help=argparse.SUPPRESS)  # one, in a child
    args = parser.parse_args()
    args.model = args.model or ("planar" if args.controller == "2d" else "3d")
    if args.condition:
        print(json.dumps(run_condition(args, args.condition)))
        return 0
    rows = []
    for name in args.only or list(CONDITIONS):
        child = [sys.executable, __file__, "--condition", name, "--params", args.params, "--controller",
                 args.controller, "--model", args.model, "--episodes", str(args.episodes),
                 "--seconds", str(args.seconds)]  # fmt: skip
        out = subprocess.run(child, capture_output=True, text=True, check=False)
        if out.returncode != 0:
            sys.stderr.write(out.stderr[-3000:])
            raise SystemExit(f"condition {name} failed (exit {out.returncode})")
        row = json.loads(out.stdout.strip().splitlines()[-1])
        rows.append(row)
        speed = "-" if row["speed_walked_mps"] is None else f"{row['speed_walked_mps']:.2f}"
        print(f"{name:16} | {CONDITIONS[name][2]:48} | walk {row['walked']:2d} / {row['episodes']} "
              f"| survival {row['survival_s_mean']:5.2f} s | speed {speed} m/s", flush=True)  # fmt: skip
    out = {"params": args.params, "controller": args.controller, "model": args.model, "episodes": args.episodes,
           "seconds": args.seconds, "init_qpos_noise": 0.02, "date": time.strftime("%Y-%m-%d"),
           "command": " ".join(["python benchmarks/sim_sensitivity.py", *sys.argv[1:]]),
           "conditions": rows}  # fmt: skip
    args.json.parent.mkdir(parents=True, exist_ok=True)
    write_json(args.json, out)
    print(f"wrote {args.json.relative_to(ROOT) if args.json.is_relative_to(ROOT) else args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

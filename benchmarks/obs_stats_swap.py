"""What undoes a clone of the reflex walker once it acts: its actor, or the drift of the running
observation statistics? (issue 14, paper mode; benchmarks/HISTORY.md section 9)

Two checkpoints of SD3 runs in excitations: the clone at the end of the cloning warm-up, and a
later one of the same set-up after the clone had acted. Each actor is rolled out (deterministic,
16 episodes x 10 s) with its own statistics and with the other's, and the shift of the
statistics is printed in units of the clone's std.

    python benchmarks/obs_stats_swap.py benchmarks/results/paper_mode/sd3_clone:56 \\
        benchmarks/results/paper_mode/sd3_hold:88 --json benchmarks/results/obs_stats_swap.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

from atsd3_jax.analysis.records import write_json


def _run_and_step(text: str) -> tuple[str, int]:
    run, _, step = text.rpartition(":")
    if not run or not step.isdigit():
        raise argparse.ArgumentTypeError(f"expected RUN_DIR:CHECKPOINT, got {text!r}")
    return run, int(step)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("clone", type=_run_and_step, help="RUN_DIR:CHECKPOINT of the clone")
    parser.add_argument("late", type=_run_and_step, help="RUN_DIR:CHECKPOINT after it acted")
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()

    import numpy as np

    from atsd3_jax.analysis.evaluation import analyse_record, gait_env, record_rollout
    from atsd3_jax.training.run import load_policy
    from atsd3_jax.training.runtime import enable_compilation_cache

    enable_compilation_cache()
    start = time.perf_counter()
    clone, late = (load_policy(run, checkpoint=step) for run, step in (args.clone, args.late))

    def with_stats(policy, other):
        return dataclasses.replace(policy, params=policy.params.replace(obs_stats=other.params.obs_stats))

    cases = {
        "clone actor, clone statistics": clone,
        "clone actor, late statistics": with_stats(clone, late),
        "late actor, clone statistics": with_stats(late, clone),
        "late actor, late statistics": late,
    }
    rows = []
    print(f"{'actor, statistics':32s} | survival (s) | walk 10 s")
    for name, policy in cases.items():
        record = record_rollout(policy, args.episodes, args.seconds)
        basics = analyse_record(record, gait_env(policy).dt, policy.config.env.gait_speed).to_json()["basics"]
        survival, walked = basics["survival_s_mean"], basics["episodes"] - basics["falls"]  # as atsd3 evaluate
        rows.append({"case": name, "survival_s_mean": round(survival, 3), "walked": walked})
        print(f"{name:32s} | {survival:12.2f} | {walked:3d} / {args.episodes}", flush=True)
    s_clone, s_late = clone.params.obs_stats, late.params.obs_stats
    shift = np.abs(np.asarray(s_late.mean) - np.asarray(s_clone.mean)) / np.asarray(s_clone.std)
    ratio = np.asarray(s_late.std) / np.asarray(s_clone.std)
    moved = shift > 0.1
    stats = {
        "mean_shift_in_clone_std": {"median": float(np.median(shift)), "max": float(shift.max())},
        "entries_shifted_over_0.1_std": int(moved.sum()),
        "std_ratio": {"min": float(ratio.min()), "max": float(ratio.max())},
        "observation_size": int(shift.size),
    }
    print(json.dumps(stats))
    wall = time.perf_counter() - start
    print(f"{wall:.1f} s")
    if args.json:
        out = {"clone": f"{args.clone[0]}:{args.clone[1]}", "late": f"{args.late[0]}:{args.late[1]}",
               "episodes": args.episodes, "seconds": args.seconds, "rows": rows, "statistics": stats,
               "wall_s": round(wall, 1)}  # fmt: skip
        write_json(args.json, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

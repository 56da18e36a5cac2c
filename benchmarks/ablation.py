"""Issue 14's ablation table: the default run with each defect fix and each lever taken out alone.

The reference ("all") is the default run (``atsd3 train``: Table 2's AT_SD3 as a residual over the
planar reflex walker) at Fig. 8's budget and seeds; each other row changes one thing
(``VARIANTS``): a fix or lever the default run has is taken out, or a lever it leaves off is put
in, so the table reads "what that fix or lever is worth here". Every
row is an ordinary ``atsd3 train`` run directory (seeds vmapped in one process), trained one
after the other, skipped once complete; ``--evaluate`` measures the gait of every seed (survival,
falls, speed, the joint RMSE in normative SDs) as Fig. 8's script does.

    python benchmarks/ablation.py --out runs/ablation                       # train (skips finished runs)
    python benchmarks/ablation.py --out runs/ablation --evaluate \
        --json benchmarks/results/ablation/gait_summary.json                 # gait of every seed, and the table
    python benchmarks/ablation.py --table benchmarks/results/ablation/gait_summary.json  # the table again

The "all" row is the same config as Fig. 8's AT_SD3 on the walking leg
(``benchmarks/algorithm_comparison.py --setup gait_adjust``; tests/test_presets.py checks it) but
for its checkpoints (every 10 chunks, with the buffer, so that a row cut by a session's end
resumes on the same trajectory), so that run directory can be copied in as ``all`` instead of
training it again. Defect fixes with no
config switch back (the parameter-noise distance, the importance-weight density, the attention
gradient, the update-ratio units) are not rows: their tests pin them.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from algorithm_comparison import REPLAY_RATIO, add_common_arguments, common_overrides, evaluate_and_write, train_all

from atsd3_jax.config import DEFAULT_RUN

# name -> (dotted overrides on the default run, what the row takes out)
WARMUP = DEFAULT_RUN["agent.actor_warmup_updates"]
VARIANTS: dict[str, tuple[dict, str]] = {
    "all": ({}, "the default run"),
    "no_obs_norm": ({"agent.normalize_observations": False}, "defect d: no observation normalisation"),
    "noise_absolute": ({"agent.noise_scale": "absolute"}, "noise in action units, not of the range"),
    "sigma_table2": ({"agent.param_noise_sigma": 1.55}, "Table 2's initial parameter-noise sigma (not 0.02)"),
    "gaussian_noise": ({"agent.param_noise": False}, "Gaussian action noise instead of parameter noise"),
    "no_residual_penalty": ({"agent.residual_penalty": 0.0}, "no pull of the residual towards the reflex gait"),
    "no_critic_warmup": ({"agent.actor_warmup_updates": 0}, "the actor moves from the first update"),
    "replay_x4": ({"train.replay_ratio": 4 * REPLAY_RATIO, "agent.actor_warmup_updates": 4 * WARMUP},
                  "4 updates per batched step, not 1 (the critics-first warm-up kept in transitions)"),
    "critic_layer_norm": ({"agent.critic_layer_norm": True}, "LayerNorm in the critics"),
    "n_step_3": ({"agent.n_step": 3}, "3-step returns"),
    "gamma_096": ({"agent.gamma": 0.96}, "gamma 0.96 (the L2M2019 winners'), not 0.99"),
    "importance_sampling": ({"agent.importance_sampling": True}, "SD3's importance weights on the K samples"),
    "action_repeat_4": ({"agent.action_repeat": 4}, "frame skip 4 (the L2M2019 winners')"),
}  # fmt: skip


# unlike Fig. 8's runs, a checkpoint with the buffer every 10 chunks, so a row cut by the end of a
# session resumes on the same trajectory (resume keys: the runs' configs are otherwise Fig. 8's)
CHECKPOINTS = ["train.checkpoint_every_chunks=10", "train.checkpoint_buffer=true"]


def planned_runs(budget: int, seeds: int) -> list[tuple[str, list[str]]]:
    """(name, ``atsd3 train`` arguments) per row: the default run (no --config), Fig. 8's train sizes."""
    base = [*common_overrides(budget), *CHECKPOINTS, f"train.num_seeds={seeds}"]
    return [(name, base + [f"{k}={v}" for k, v in overrides.items()]) for name, (overrides, _) in VARIANTS.items()]


JOINTS = ("hip_adduction", "hip_flexion", "knee_flexion", "ankle_dorsiflexion")


def markdown_table(summary: dict[str, dict]) -> str:
    """The ablation table for RESULTS.md from ``--evaluate``'s summary, rows in ``VARIANTS`` order:
    survival, falls, distance, speed, evaluation return and the joint RMSE in normative SDs (mean
    over the seeds that completed gait cycles)."""
    lines = ["| row | what it changes | survival (s): mean, per seed | falls | distance (m) | speed (m/s) "
             "| return | RMSE (SD): hip ad, hip flex, knee, ankle |",
             "|---|---|---|---:|---:|---:|---:|---|"]  # fmt: skip
    for name, (_, what) in VARIANTS.items():
        row = summary.get(name)
        if row is None:
            lines.append(f"| {name} | {what} | not run | | | | | |")
            continue
        per_seed = ", ".join(f"{v:.2f}" for v in row["survival_s_per_seed"])
        distance = sum(row["distance_m_per_seed"]) / len(row["distance_m_per_seed"])
        ret = sum(row["eval_return_per_seed"]) / len(row["eval_return_per_seed"])
        metrics = row["metrics_both_legs_per_seed_with_cycles"]
        means = [sum(m[j]["rmse_sd"] for m in metrics) / len(metrics) for j in JOINTS] if metrics else []
        rmse = " / ".join(f"{v:.2f}" for v in means) or "-"
        lines.append(f"| {name} | {what} | {row['survival_s_mean']:.2f} ({per_seed}) "
                     f"| {row['falls']} / {row['seeds'] * row['episodes_per_seed']} | {distance:.1f} "
                     f"| {row['walking_speed_mps']:.2f} | {ret:.1f} | {rmse} |")  # fmt: skip
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_common_arguments(parser, "runs/ablation", 96_000)
    parser.add_argument("--table", type=Path, default=None,
                        help="print the table of this gait summary (--evaluate's --json) and exit")  # fmt: skip
    args = parser.parse_args()
    if args.table:
        print(markdown_table(json.loads(args.table.read_text())))
        return 0
    if args.evaluate:
        print(markdown_table(evaluate_and_write(args.out, args, by_run=True)))
        return 0
    return train_all(args.out, planned_runs(args.budget, args.seeds), args.only)


if __name__ == "__main__":
    sys.exit(main())

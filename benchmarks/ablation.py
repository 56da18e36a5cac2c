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

``--set hold`` is issue 32's ablation: the levers against a policy that walks and then unlearns
it, each alone, on the default run itself (its own budget, evaluations every 25 chunks and
checkpoints; ``HOLD_VARIANTS``), 2 seeds; its table adds, per seed, how many in-training
evaluations after the first one that walked 4 of 4 walked 4 of 4 as well (the issue's moonshot is
all of them):

    python benchmarks/ablation.py --set hold --out runs/hold
    python benchmarks/ablation.py --set hold --out runs/hold --evaluate --skip-evaluated \
        --json benchmarks/results/ablation_hold/gait_summary.json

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

from algorithm_comparison import (
    REPLAY_RATIO,
    add_common_arguments,
    common_overrides,
    evaluate_all,
    train_all,
    write_summary,
)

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


# issue 32's levers, each alone on the default run (its own sizes), off in the default run; the
# collapse that section 17 of benchmarks/HISTORY.md traced began with the autoencoder's latent
ACTOR_UPDATES = (DEFAULT_RUN["train.total_env_steps"] // DEFAULT_RUN["train.num_envs"]
                 - DEFAULT_RUN["agent.actor_warmup_updates"])  # one update per batched step  # fmt: skip
HOLD_VARIANTS: dict[str, tuple[dict, str]] = {
    "all": ({}, "the default run"),
    "actor_lr_decay": ({"agent.actor_lr_decay_updates": ACTOR_UPDATES},
                       "the actor's Adam step decays (cosine) to 0.1x (the default final fraction) over its updates"),
    "rollback": ({"train.rollback_drop": 0.25},
                 "an evaluation 25 % below the seed's best restores its learner to the best's"),
    "ae_target": ({"agent.ae_target_tau": 0.05}, "a target encoder (SAC-AE's, tau 0.05) for the TD target"),
    "ae_tanh": ({"agent.ae_latent_tanh": True}, "the latent bounded by tanh"),
    "penalty_02": ({"agent.residual_penalty": 0.2}, "half the residual's pull towards the reflex gait (0.2, not 0.4)"),
}  # fmt: skip
HOLD_SEEDS = 2
SETS = {"fixes": VARIANTS, "hold": HOLD_VARIANTS}

# unlike Fig. 8's runs, a checkpoint with the buffer every 10 chunks, so a row cut by the end of a
# session resumes on the same trajectory (resume keys: the runs' configs are otherwise Fig. 8's)
CHECKPOINTS = ["train.checkpoint_every_chunks=10", "train.checkpoint_buffer=true"]


def planned_runs(budget: int, seeds: int, variant_set: str = "fixes") -> list[tuple[str, list[str]]]:
    """(name, ``atsd3 train`` arguments) per row: the default run (no --config), with Fig. 8's train
    sizes (``fixes``) or its own (``hold``: only the budget where it is not the default run's)."""
    if variant_set == "hold":
        base = [f"train.num_seeds={seeds}"]
        if budget != DEFAULT_RUN["train.total_env_steps"]:
            base.append(f"train.total_env_steps={budget}")
    else:
        base = [*common_overrides(budget), *CHECKPOINTS, f"train.num_seeds={seeds}"]
    variants = SETS[variant_set]
    return [(name, base + [f"{k}={v}" for k, v in overrides.items()]) for name, (overrides, _) in variants.items()]


def evaluations_held(metrics_path: Path) -> list[tuple[int, int]]:
    """Per seed, from a run's ``metrics.jsonl``: (in-training evaluations after the first one in
    which every episode walked, how many of them every episode walked as well); (0, 0) for a seed
    that never walked them all."""
    walked = [json.loads(line)["eval/walked_per_seed"] for line in metrics_path.read_text().splitlines()
              if '"eval/walked_per_seed"' in line]  # fmt: skip
    held = []
    for seed in range(len(walked[0]) if walked else 0):
        series = [w[seed] for w in walked]
        first = next((i for i, w in enumerate(series) if w == 1.0), None)
        later = [] if first is None else series[first + 1 :]
        held.append((len(later), sum(w == 1.0 for w in later)))
    return held


JOINTS = ("hip_adduction", "hip_flexion", "knee_flexion", "ankle_dorsiflexion")


def markdown_table(summary: dict[str, dict], variant_set: str = "fixes") -> str:
    """The ablation table for RESULTS.md from ``--evaluate``'s summary, rows in the set's order:
    survival, falls, distance, speed, evaluation return and the joint RMSE in normative SDs (mean
    over the seeds that completed gait cycles); ``hold`` adds the in-training evaluations held."""
    hold = variant_set == "hold"
    held = " evaluations held, per seed |" if hold else ""
    lines = ["| row | what it changes | survival (s): mean, per seed | falls | distance (m) | speed (m/s) "
             "| return | RMSE (SD): hip ad, hip flex, knee, ankle |" + held,
             "|---|---|---|---:|---:|---:|---:|---|" + ("---|" if hold else "")]  # fmt: skip
    for name, (_, what) in SETS[variant_set].items():
        row = summary.get(name)
        if row is None:
            lines.append(f"| {name} | {what} | not run | | | | | |" + (" |" if hold else ""))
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
        if hold:
            lines[-1] += " " + ", ".join(f"{k} of {n}" for n, k in row["evaluations_held_per_seed"]) + " |"
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_common_arguments(parser, "runs/ablation", None)
    parser.add_argument("--set", choices=tuple(SETS), default="fixes", dest="variant_set",
                        help="fixes: issue 14's rows at Fig. 8's sizes (96,000 transitions, 3 seeds); hold: "
                             "issue 32's levers on the default run itself (its 500,000, 2 seeds)")  # fmt: skip
    parser.add_argument("--table", type=Path, default=None,
                        help="print the table of this gait summary (--evaluate's --json) and exit")  # fmt: skip
    args = parser.parse_args()
    hold = args.variant_set == "hold"
    if args.budget is None:
        args.budget = DEFAULT_RUN["train.total_env_steps"] if hold else 96_000
    if args.seeds is None:
        args.seeds = HOLD_SEEDS if hold else 3
    if args.table:
        print(markdown_table(json.loads(args.table.read_text()), args.variant_set))
        return 0
    if args.evaluate:
        summary = evaluate_all(args.out, args.episodes, args.seconds, args.only, args.skip_evaluated, by_run=True)
        for name, row in summary.items() if hold else ():
            row["evaluations_held_per_seed"] = evaluations_held(args.out / name / "metrics.jsonl")
        print(markdown_table(write_summary(summary, args), args.variant_set))
        return 0
    return train_all(args.out, planned_runs(args.budget, args.seeds, args.variant_set), args.only)


if __name__ == "__main__":
    sys.exit(main())

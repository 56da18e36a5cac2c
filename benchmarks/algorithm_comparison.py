"""Fig. 8 on this machine: the paper's six algorithms on ``l2m2019`` at one fixed sample budget.

Every algorithm gets the same env (the default ``l2m2019`` config, R_b + R_g), the same 32 envs,
the same number of transitions per seed and the same seeds. The SD3 family (AT_SD3, SD3_AE, SD3,
TD3, DDPG) vmaps its seeds in one process (``train.num_seeds``); brax PPO runs one process per
seed (``train.seed`` = 0, 1, 2). Each run is an ordinary ``atsd3 train`` run directory, so
``atsd3 compare``, ``atsd3 evaluate`` and ``atsd3 report`` read them afterwards. Runs already
complete are skipped, so the script can be restarted after an interruption.

    python benchmarks/algorithm_comparison.py --out runs/comparison            # train (skips finished runs)
    python benchmarks/algorithm_comparison.py --out runs/comparison --evaluate \
        --json benchmarks/results/comparison/gait_summary.json                  # gait of every seed
    atsd3 compare runs/comparison/*/ --out benchmarks/results/comparison      # Fig. 8

``--setup gait_adjust`` runs the same six on the set-up that walks (issue 14): each policy a
residual over the planar reflex walker ``params_2D_pace`` with ``configs/gait_adjust_planar.yaml``'s
env, base controller and residual settings (``setup_overrides``), each algorithm keeping its own
learner settings and the comparison's replay ratio; the preset's critics-first actor warm-up is
kept in transitions (40,000), so the actors move from transition 50,000 on:

    python benchmarks/algorithm_comparison.py --setup gait_adjust --budget 96000 \
        --out runs/comparison_gait_adjust

``--setup gait_adjust_3d`` is the same on the 3-D leg (issue 33's Fig. 8 in 3-D): each policy offsets
the 3-D walker's 56 reflex parameters (``configs/gait_adjust_3d.yaml``: benchmarks/results/reflex/walk3d_stage2,
the ``3d_yaw`` controller, ``agent.residual_space: reflex_params``), R_b + R_g on the four joints.

brax PPO trains in iterations of ppo.batch_size * ppo.num_minibatches * ppo.unroll_length =
10,240 transitions and rounds its run up to whole iterations per evaluation epoch; with
``ppo.num_evals=3`` it takes 81,920 transitions for a budget of 64,000 (the log says so).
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
OFF_POLICY_PRESETS = ("at_sd3", "sd3_ae", "sd3", "td3", "ddpg")
REPLAY_RATIO = 0.03125  # the presets' (1 update per batched step of 32 envs), for every algorithm


def common_overrides(budget: int) -> list[str]:
    return [
        "train.num_envs=32",
        "train.steps_per_chunk=50",
        f"train.replay_ratio={REPLAY_RATIO}",
        f"train.total_env_steps={budget}",
        f"train.buffer_capacity={max(budget, 1600)}",
        "train.eval_every_chunks=10",
        "train.eval_envs=4",
        "train.checkpoint_every_chunks=0",
        "train.keep_checkpoints=1",
        "train.checkpoint_buffer=false",
    ]


SETUP_CONFIGS = {
    "gait_adjust": ROOT / "configs" / "gait_adjust_planar.yaml",
    "gait_adjust_3d": ROOT / "configs" / "gait_adjust_3d.yaml",
}
# what a gait-adjustment setup takes from its config: the env, the reflex walker under a residual
# (and the residual's space where the config names one), and (off-policy only) the residual's pull,
# the critics-first actor warm-up and warm-up actions from the policy; each algorithm keeps its own
# learner settings, except AT_SD3's parameter noise (Table 2's sigma 1.55 saturates every
# correction and topples the walker)
GAIT_ADJUST_AGENT = ("base_controller", "base_params", "base_mode", "base_fix_quirks", "residual_space",
                     "residual_scale")  # fmt: skip
GAIT_ADJUST_OFF_POLICY = ("residual_penalty",)


def actor_warmup_updates(agent: dict, train: dict) -> int:
    """The preset's critics-first warm-up, kept in transitions at the comparison's replay ratio:
    5,000 updates at 0.125 are 40,000 transitions, so 1,250 updates at 1/32."""
    return round(agent["actor_warmup_updates"] / train["replay_ratio"] * REPLAY_RATIO)


def setup_overrides(setup: str, preset: str) -> list[str]:
    """Dotted overrides that put a preset on ``setup``: "paper" (the default env, excitations
    directly), "gait_adjust" (each algorithm's policy a residual over the planar reflex walker) or
    "gait_adjust_3d" (the same over the 3-D walker, in its reflex parameters)."""
    if setup == "paper":
        return []
    import yaml

    adjust = yaml.safe_load(SETUP_CONFIGS[setup].read_text())
    agent, train = adjust["agent"], adjust["train"]
    out = [f"env.{k}={json.dumps(v)}" for k, v in adjust["env"].items()]
    out += [f"agent.{k}={agent[k]}" for k in GAIT_ADJUST_AGENT if k in agent]
    if preset != "ppo":
        out += [f"agent.{k}={agent[k]}" for k in GAIT_ADJUST_OFF_POLICY]
        out.append(f"agent.actor_warmup_updates={actor_warmup_updates(agent, train)}")
        out += [
            f"train.warmup_actions={train['warmup_actions']}",
            f"train.warmup_transitions={train['warmup_transitions']}",
        ]
    if preset == "at_sd3":
        out.append(f"agent.param_noise_sigma={agent['param_noise_sigma']}")
    return out


def planned_runs(budget: int, seeds: int, setup: str = "paper") -> list[tuple[str, list[str]]]:
    runs = []
    for preset in OFF_POLICY_PRESETS:
        argv = ["--config", f"configs/{preset}.yaml", *common_overrides(budget), f"train.num_seeds={seeds}"]
        runs.append((preset, argv + setup_overrides(setup, preset)))
    for seed in range(seeds):
        argv = ["--config", "configs/ppo.yaml", *common_overrides(budget), f"train.seed={seed}", "ppo.num_evals=3"]
        runs.append((f"ppo-seed{seed}", argv + setup_overrides(setup, "ppo")))
    return runs


def has_checkpoint(run_dir: Path) -> bool:
    return (run_dir / "checkpoints").is_dir() and any((run_dir / "checkpoints").iterdir())


def is_complete(run_dir: Path) -> bool:
    return has_checkpoint(run_dir) and (run_dir / "finished.json").exists()


def evaluate_all(
    out: Path, episodes: int, seconds: float, only=None, skip_done: bool = False, by_run: bool = False
) -> dict:
    """``evaluate_run`` for every seed of every finished run; per group (the algorithm variant, or
    with ``by_run`` the run directory) the gait summary (mean over seeds)."""
    from atsd3_jax.analysis import evaluation
    from atsd3_jax.training.runtime import enable_compilation_cache

    enable_compilation_cache()
    groups: dict[str, list[dict]] = {}
    for run_dir in sorted(p for p in out.iterdir() if is_complete(p) and (not only or p.name in only)):
        config = json.loads((run_dir / "config.json").read_text())
        seeds = 1 if config["agent"]["algorithm"] == "ppo" else config["train"]["num_seeds"]
        for seed in range(seeds):
            done = evaluation.eval_dir(run_dir, seed) / "gait_metrics.json"
            if skip_done and done.is_file():
                result = json.loads(done.read_text())
            else:
                result = evaluation.evaluate_run(run_dir, episodes, seconds, seed=seed, log=lambda *_: None)
            groups.setdefault(run_dir.name if by_run else result["run"]["variant"], []).append(result)
            b = result["basics"]
            print(f"{run_dir.name} seed {seed}: survival {b['survival_s_mean']:.2f} s, {b['falls']} falls, "
                  f"{result['cycles']['both']} gait cycles, return {sum(result['episode_return']) / episodes:.2f}",
                  flush=True)  # fmt: skip
    summary = {}
    for variant, results in groups.items():
        basics = [r["basics"] for r in results]
        with_cycles = [r for r in results if r["metrics"]["both"] is not None]
        summary[variant] = {
            "seeds": len(results),
            "episodes_per_seed": episodes,
            "seconds": seconds,
            "survival_s_mean": float(sum(b["survival_s_mean"] for b in basics) / len(basics)),
            "survival_s_per_seed": [round(b["survival_s_mean"], 3) for b in basics],
            "falls": sum(b["falls"] for b in basics),
            "walking_speed_mps": float(sum(b["walking_speed_mps"] for b in basics) / len(basics)),
            "distance_m_per_seed": [round(b["distance_m_mean"], 3) for b in basics],
            "gait_cycles_per_seed": [r["cycles"]["both"] for r in results],
            "eval_return_per_seed": [round(sum(r["episode_return"]) / episodes, 3) for r in results],
            "metrics_both_legs_per_seed_with_cycles": [r["metrics"]["both"] for r in with_cycles],
        }
    return summary


def train_all(out: Path, planned: list[tuple[str, list[str]]], only=None) -> int:
    """Each planned run an ``atsd3 train`` process in ``out/<name>``, one after the other: complete
    runs are skipped, a started one is resumed. 0 when every run that ran exited 0."""
    out.mkdir(parents=True, exist_ok=True)
    summary = []
    for name, argv in planned:
        if only and name not in only:
            continue
        run_dir = out / name
        if is_complete(run_dir):
            print(f"{name}: complete, skipped", flush=True)
            continue
        cmd = [sys.executable, "-m", "atsd3_jax.cli", "train", "--run-dir", str(run_dir), *argv]
        if run_dir.exists() and not has_checkpoint(run_dir):  # stopped before its first checkpoint
            aside = run_dir.with_name(f"{name}.incomplete-{time.strftime('%Y%m%d-%H%M%S')}")
            run_dir.rename(aside)
            print(f"{name}: no checkpoint to resume from; moved to {aside.name}, starting again", flush=True)
        elif run_dir.exists():
            cmd = [sys.executable, "-m", "atsd3_jax.cli", "train", "--resume", str(run_dir)]
        print(f"{name}: {' '.join(cmd[2:])}", flush=True)
        start = time.perf_counter()
        code = subprocess.call(cmd, cwd=ROOT)
        wall = time.perf_counter() - start
        summary.append({"run": name, "exit_code": code, "process_wall_s": wall})
        print(f"{name}: exit {code} after {wall:.0f} s", flush=True)
        if code == 0:
            (run_dir / "finished.json").write_text(json.dumps(summary[-1]) + "\n")
    return 0 if all(s["exit_code"] == 0 for s in summary) else 1


def evaluate_and_write(out: Path, args: argparse.Namespace, by_run: bool = False) -> dict:
    """``--evaluate``: ``evaluate_all`` printed, and written to ``--json`` when given; returns it."""
    return write_summary(evaluate_all(out, args.episodes, args.seconds, args.only, args.skip_evaluated, by_run), args)


def write_summary(summary: dict, args: argparse.Namespace) -> dict:
    """``summary`` printed, and written to ``--json`` when given; returns it."""
    print(json.dumps(summary, indent=1))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        write_json(args.json, summary)
    return summary


def add_common_arguments(parser: argparse.ArgumentParser, out: str, budget: int | None) -> None:
    """The options this script shares with benchmarks/ablation.py (``budget`` None: the seeds' and
    the budget's defaults are the caller's)."""
    parser.add_argument("--out", type=Path, default=Path(out), help="parent of the run directories")
    parser.add_argument("--budget", type=int, default=budget, help="transitions per seed")
    parser.add_argument("--seeds", type=int, default=None if budget is None else 3)
    parser.add_argument("--only", nargs="*", default=None, help="run names to run (default: all)")
    parser.add_argument("--evaluate", action="store_true", help="evaluate the finished runs' gait instead")
    parser.add_argument("--episodes", type=int, default=8, help="with --evaluate: episodes per seed")
    parser.add_argument("--seconds", type=float, default=10.0, help="with --evaluate: seconds per episode")
    parser.add_argument("--json", type=Path, default=None, help="with --evaluate: write the gait summary here")
    parser.add_argument("--skip-evaluated", action="store_true", help="with --evaluate: reuse gait_metrics.json files")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_common_arguments(parser, "runs/comparison", 64_000)
    parser.add_argument("--setup", choices=("paper", *SETUP_CONFIGS), default="paper",
                        help="paper: the default env, excitations directly; gait_adjust: a residual over the "
                             "planar reflex walker (configs/gait_adjust_planar.yaml); gait_adjust_3d: over the "
                             "3-D walker's reflex parameters (configs/gait_adjust_3d.yaml)")  # fmt: skip
    args = parser.parse_args()
    if args.evaluate:
        evaluate_and_write(args.out, args)
        return 0
    return train_all(args.out, planned_runs(args.budget, args.seeds, args.setup), args.only)


if __name__ == "__main__":
    sys.exit(main())

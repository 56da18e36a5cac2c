"""The recorded benchmark figures (benchmarks/results/*.json) against the issues' targets.

Speed is measured by the benchmark scripts, never timed here; these tests keep each recorded
figure next to its target, so a target not reached yet stays visible (strict xfail) until a new
measurement reaches it.
"""

import json
from pathlib import Path

import pytest

RESULTS = Path(__file__).resolve().parents[1] / "benchmarks" / "results"


def _load(name):
    return json.loads((RESULTS / name).read_text())


def test_env_speed_target():
    """Issue 3: at least 1,740 control steps/s at batch 256 (the batched MJX env, 2 cores)."""
    assert _load("env_speed.json")["mjx_env_steps_per_s"] >= 1740


def test_learner_speed_records_every_variant():
    record = _load("learner_speed.json")
    for key in ("sd3_updates_per_s", "td3_updates_per_s", "ddpg_updates_per_s", "torch_sd3_updates_per_s"):
        assert record[key] > 0
    chunk = record["chunk"]
    assert chunk["buffer_gib"] > 6.7 and chunk["env_steps_per_s"] > 0 and chunk["compile_s"] > 0


@pytest.mark.xfail(
    strict=True,
    reason="measured SD3 JAX / PyTorch = 2.6x (benchmarks/RESULTS.md section 4), target 5x: "
    "the K = 50 target is float32 matmul-bound on 2 cores",
)
def test_sd3_update_speed_target():
    """Issue 4: SD3 updates/s at Table 2 sizes at least 5x the PyTorch peer, side by side."""
    assert _load("learner_speed.json")["sd3_vs_torch"] >= 5.0


def test_at_sd3_update_speed_target():
    """Issue 5: AT_SD3 (attention over 10 pairs per state at batch 256) at least 0.5x plain SD3."""
    assert _load("learner_speed_at_sd3.json")["at_sd3_vs_sd3"] >= 0.5


def test_the_six_algorithm_comparison_is_recorded():
    """Issue 7: the paper's six algorithms on l2m2019, 3 seeds each, one sample budget, with figures and gait."""
    summary = _load("comparison/comparison.json")["summary"]
    assert set(summary) == {"AT_SD3", "SD3_AE", "SD3", "TD3", "DDPG", "PPO"}
    assert all(s["seeds"] == 3 for s in summary.values())
    budgets = {s["env_steps_per_seed"] for k, s in summary.items() if k != "PPO"}
    assert budgets == {64_000} and summary["PPO"]["env_steps_per_seed"] >= 64_000
    for stem in ("train_return_vs_episodes", "eval_return_vs_env_steps", "eval_return_vs_wall_s"):
        assert (RESULTS / "comparison" / f"{stem}.png").is_file() and (RESULTS / "comparison" / f"{stem}.svg").is_file()
    gait = _load("comparison/gait_summary.json")
    assert set(gait) == set(summary) and all(g["seeds"] == 3 and g["episodes_per_seed"] == 8 for g in gait.values())

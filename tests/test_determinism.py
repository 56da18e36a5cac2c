"""Runs repeat exactly: the default run's set-up (AT_SD3 with attention, autoencoder and parameter
noise as a residual over the planar reflex walker, in-training evaluations), small, trained twice
in two fresh processes on this machine, logs the same figures chunk by chunk and ends with the same
parameters, bit for bit. Only wall-clock figures may differ. (Across machines: docs/learner.md.)"""

import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
from sizes import SMALL_AT_SD3

from atsd3_jax.training.run import load_policy

ROOT = Path(__file__).resolve().parents[1]
# configs/default.yaml at a test's size; the actor moves (actor_warmup_updates) before the end
SMALL = {
    **SMALL_AT_SD3, "agent.actor_warmup_updates": 20, "agent.param_noise_interval": 5, "train.steps_per_chunk": 10,
    "train.total_env_steps": 480, "train.eval_envs": 2, "train.eval_max_steps": 30, "train.eval_every_chunks": 4,
    "train.checkpoint_every_chunks": 0,
}  # fmt: skip
CLOCK_KEYS = ("wall_s", "chunk_s", "sps", "eta_s", "compile_s", "eval_s", "update_s", "env_s")


def _train(run_dir: Path) -> None:
    overrides = [f"{k}={json.dumps(v)}" for k, v in SMALL.items()]
    done = subprocess.run(
        [sys.executable, "-m", "atsd3_jax.cli", "train", "--config", "configs/default.yaml", "--run-dir", str(run_dir),
         *overrides],
        cwd=ROOT, env={**os.environ, "PYTHONUNBUFFERED": "1"}, capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr


def _figures(run_dir: Path) -> list[dict]:
    lines = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    return [{k: v for k, v in line.items() if not k.endswith(CLOCK_KEYS)} for line in lines]


def test_two_processes_train_the_same_run_bit_for_bit(tmp_path):
    first, second = tmp_path / "first", tmp_path / "second"
    _train(first)
    _train(second)
    a, b = _figures(first), _figures(second)
    assert len(a) == 12 and any("eval/episode_return" in line for line in a)
    assert a[-1]["learner/actor_loss"] != 0.0  # the actor has moved
    for chunk, (x, y) in enumerate(zip(a, b, strict=True)):
        assert x == y, f"chunk {chunk + 1}: " + str({k: (x[k], y.get(k)) for k in x if x[k] != y.get(k)})
    params = [jax.tree.leaves(jax.device_get(load_policy(run, whole=False).params)) for run in (first, second)]
    for x, y in zip(*params, strict=True):
        np.testing.assert_array_equal(x, y)

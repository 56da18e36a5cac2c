"""Test set-up: JAX on CPU, the persistent compilation cache on, shared compiled fixtures."""

import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")

import pytest

from atsd3_jax.runtime import enable_compilation_cache

enable_compilation_cache()


@pytest.fixture(scope="session")
def mj_model():
    from envs import load_mj_model

    return load_mj_model()


@pytest.fixture(scope="session")
def physics(mj_model):
    from envs.physics import LegPhysics

    return LegPhysics(mj_model)


@pytest.fixture(scope="session")
def rollouts():
    from envs.model.fidelity import load_rollouts

    return load_rollouts()


@pytest.fixture(scope="session")
def native_replays(mj_model, rollouts):
    from envs.model.fidelity import replay_all_native

    return replay_all_native(mj_model, rollouts)


@pytest.fixture(scope="session")
def mjx_replays(physics, rollouts):
    """The 3 OpenSim patterns replayed through MJX at once (one compile), float32."""
    import numpy as np

    from envs.model.fidelity import REPLAY_SECONDS, replay_mjx

    n = round(REPLAY_SECONDS / 0.01)
    actions = np.stack([np.asarray(r["actions"])[:n] for r in rollouts["rollouts"]])
    qpos, compiled = replay_mjx(physics, actions)
    return {r["pattern"]: qpos[i] for i, r in enumerate(rollouts["rollouts"])}, compiled


@pytest.fixture(scope="session")
def smoke_leg_run(tmp_path_factory):
    """``atsd3 train --config configs/smoke.yaml`` in a fresh process (tiny AT_SD3 on the leg), run once
    per session: (run directory, the process's output). Tests that write into it use a copy."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    path = tmp_path_factory.mktemp("smoke_leg") / "smoke"
    done = subprocess.run(
        [sys.executable, "-m", "atsd3_jax.cli", "train", "--config", "configs/smoke.yaml", "--run-dir", str(path)],
        cwd=root,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
        capture_output=True,
        text=True,
        timeout=900,
    )
    output = done.stdout + done.stderr
    assert done.returncode == 0, output
    return path, output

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

"""Whole-body behaviour of the leg under fixed excitations, against what OpenSim's env did."""

import numpy as np
import pytest

from envs import coordinates_to_qpos
from envs.physics import NativeLegPhysics

# osim-rl L2M2019Env on OpenSim 4.6 (../shared notes, L2M2019_env_facts.md): every all-zero
# excitation episode ends (pelvis below 0.6 m) after 93 steps; random U(0, 1) after 101-102.
OPENSIM_ZERO_EXCITATION_FALL_STEP = 93


def _fall_step(mj_model, excitation_fn, max_steps=300):
    physics = NativeLegPhysics(mj_model)
    physics.reset(coordinates_to_qpos(mj_model, {}))
    for t in range(1, max_steps + 1):
        physics.step(excitation_fn(t), 10)
        assert np.all(np.isfinite(physics.data.qpos))
        if physics.data.qpos[mj_model.joint("pelvis_ty").qposadr[0]] < 0.6:
            return t
    return None


def test_zero_excitation_falls_when_opensim_does(mj_model):
    step = _fall_step(mj_model, lambda t: np.zeros(mj_model.nu))
    assert step == pytest.approx(OPENSIM_ZERO_EXCITATION_FALL_STEP, rel=0.10)


def test_random_excitation_stays_finite_and_falls(mj_model):
    rng = np.random.default_rng(1)
    step = _fall_step(mj_model, lambda t: rng.uniform(0, 1, mj_model.nu))
    assert step is not None and 60 < step < 160


def test_full_excitation_is_stable(mj_model):
    """All muscles fully on for 1 s: stiff tendons and co-contraction, nothing blows up."""
    physics = NativeLegPhysics(mj_model)
    physics.reset(coordinates_to_qpos(mj_model, {}))
    for _ in range(100):
        info = physics.step(np.ones(mj_model.nu), 10)
    assert np.all(np.isfinite(physics.data.qpos)) and np.all(np.abs(physics.data.qvel) < 100)
    assert np.all(physics.muscle.activation > 0.99)
    assert np.all(np.isfinite(info.fiber.tendon_force))

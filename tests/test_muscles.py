"""Thelen 2003 muscle: OpenSim's reset equilibrium, curve properties, stable fiber integration."""

import numpy as np
import pytest

from envs.leg_model import MUSCLES
from envs.model.fidelity import L2M_ACTION_MUSCLES
from envs.model.osim_reference import load_reference
from envs.muscles import (
    MuscleState,
    ThelenParams,
    _dlceN,
    activation_step,
    equilibrium_fiber_length,
    fiber_state,
    fiber_step,
    tendon_force_length,
)

REF = load_reference()


@pytest.fixture(scope="module")
def params(mj_model):
    return ThelenParams.from_model(mj_model)


def test_parameters_are_the_osim_values(params):
    effective = REF["effective_muscle_parameters_opensim_4_6"]["muscles"]
    osim = {m["name"]: m for m in REF["muscles"]}
    for i, name in enumerate(MUSCLES):
        assert params.max_isometric_force[i] == pytest.approx(osim[name]["max_isometric_force"])
        assert params.tendon_slack_length[i] == pytest.approx(osim[name]["tendon_slack_length"])
        assert params.FmaxTendonStrain[i] == pytest.approx(effective[name]["FmaxTendonStrain"])
        assert params.KshapePassive[i] == pytest.approx(effective[name]["KshapePassive"])
        assert params.max_contraction_velocity[i] == 15.0


def test_reset_equilibrium_reproduces_l2m2019_observation(params):
    """Fiber force and length at the reset pose, from OpenSim's MTU lengths, to the obs' 4 decimals."""
    mtu = np.array([REF["reference_kinematics_opensim_4_6"]["poses"]["default"]["mtu_length"][m] for m in MUSCLES])
    a = np.full(len(MUSCLES), 0.05)
    lengths = equilibrium_fiber_length(mtu, a, params, np)
    state = fiber_state(lengths, mtu, a, params, np)
    obs = np.asarray(REF["l2m2019env_reference"]["obs_body_97_at_reset"])
    for side, offset in (("r", 9 + 11), ("l", 9 + 44 + 11)):
        for k, muscle in enumerate(L2M_ACTION_MUSCLES):
            i = MUSCLES.index(f"{muscle}_{side}")
            f, l, v = obs[offset + 3 * k : offset + 3 * k + 3]
            assert state.fiber_force[i] / params.max_isometric_force[i] == pytest.approx(f, abs=6e-5), muscle
            assert lengths[i] / params.optimal_fiber_length[i] == pytest.approx(l, abs=6e-5), muscle
            assert abs(state.fiber_velocity[i]) < 1e-9 and v == 0.0


def test_tendon_curve(params):
    e0 = params.FmaxTendonStrain
    assert np.all(tendon_force_length(-0.01 + 0 * e0, params, np) == 0.0)
    assert tendon_force_length(e0, params, np) == pytest.approx(np.ones_like(e0), abs=1e-9)  # Fmax at e0
    exp3 = np.exp(3.0)
    e_toe = 99.0 * e0 * exp3 / (166.0 * exp3 - 67.0)
    below = tendon_force_length(e_toe - 1e-9, params, np)
    above = tendon_force_length(e_toe + 1e-9, params, np)
    assert below == pytest.approx(above, abs=1e-6)
    assert below == pytest.approx(np.full_like(e0, 0.33), abs=1e-6)


def test_force_velocity_inverse_is_continuous_and_monotone(params):
    a, afl = 0.6, 0.6 * 0.9
    forces = np.linspace(-0.2, 1.6, 2001) * afl
    p = params._replace(**{k: getattr(params, k)[0] for k in ("Af", "Flen", "fv_linear_extrap_threshold")})
    v = _dlceN(a, afl, forces, p, np)
    assert np.all(np.diff(v) > 0)  # more force, faster lengthening
    assert np.max(np.abs(np.diff(v))) < 0.02  # no jumps at the extrapolation thresholds
    assert _dlceN(a, afl, np.array(afl), p, np) == pytest.approx(0.0, abs=1e-12)  # isometric
    assert _dlceN(a, afl, np.array(0.0), p, np) == pytest.approx(-(0.25 + 0.75 * a))  # unloaded: max speed


def test_activation_rises_faster_than_it_falls(params):
    up = activation_step(np.full(22, 0.05), np.ones(22), 0.01, params, np)
    down = activation_step(np.full(22, 0.95), np.zeros(22), 0.01, params, np)
    assert np.all(up > 0.05) and np.all(down < 0.95)
    assert np.all(up - 0.05 > 0.95 - down)
    a = np.full(22, 0.05)
    for _ in range(200):
        a = activation_step(a, np.full(22, 0.3), 0.001, params, np)
    assert a == pytest.approx(np.full(22, 0.3), abs=1e-6)


@pytest.mark.parametrize("dt", [0.001, 0.01])
@pytest.mark.parametrize("start", [0.95, 1.05])
def test_fiber_integration_is_stable_for_stiff_tendons(params, dt, start):
    """At minimum activation (the stiffest case), even 10 ms steps settle on equilibrium."""
    mtu = np.array([REF["reference_kinematics_opensim_4_6"]["poses"]["default"]["mtu_length"][m] for m in MUSCLES])
    a = np.full(22, 0.01)
    target = equilibrium_fiber_length(mtu, a, params, np)
    state = MuscleState(a, target * start)
    errors = []
    for _ in range(round(2.0 / dt)):
        state = fiber_step(state, mtu, np.zeros(22), dt, params, np)
        errors.append(np.abs(state.fiber_length / target - 1).max())
    assert np.all(np.isfinite(errors))
    assert max(errors) <= abs(start - 1) + 1e-9  # never further off than the start
    assert errors[-1] < 1e-9

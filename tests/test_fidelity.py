"""Fidelity targets of the MJCF leg against OpenSim (figures in benchmarks/RESULTS.md)."""

import numpy as np
import pytest

from envs.leg_model import COORDINATES
from envs.model import fidelity

TARGETS = fidelity.TARGETS


@pytest.fixture(scope="module")
def geometry(mj_model):
    return fidelity.geometry_errors(mj_model)


def test_mtu_lengths_within_2_percent(geometry):
    worst = max(abs(r["length_rel_error"]) for pose in geometry.values() for r in pose.values())
    assert 100 * worst <= TARGETS["max_length_error_pct"]


def test_moment_arm_rms_within_5_mm(geometry):
    summary = fidelity.geometry_summary(geometry)
    assert summary["moment_arm_rms_mm"] <= TARGETS["moment_arm_rms_mm"]


def test_moment_arm_signs_match_opensim(geometry):
    """Every moment arm larger than 1 cm in OpenSim has the same sign in the model."""
    from envs.model.osim_reference import load_reference

    poses = load_reference()["reference_kinematics_opensim_4_6"]["poses"]
    for pose, rows in geometry.items():
        for muscle, row in rows.items():
            for coord, err in row["moment_arm_errors"].items():
                ref = poses[pose]["moment_arms"][muscle][coord]
                if abs(ref) > 0.01:
                    assert np.sign(ref + err) == np.sign(ref), (pose, muscle, coord)


def test_native_replay_within_30_percent_of_frozen_pose(native_replays, rollouts):
    coords, grf = native_replays
    errors = fidelity.replay_errors(coords, rollouts, grf=grf)
    assert set(errors) == {"rest005", "extensors_both", "sine"}
    ratios = [e["ratio"] for e in errors.values()]
    assert np.mean(ratios) <= TARGETS["mean_replay_ratio"], errors
    for e in errors.values():
        assert e["frozen_rmse_deg"] > 5.0  # the patterns really move the model


def test_reset_contact_forces_match_opensim(mj_model):
    q = fidelity.quiet_standing(mj_model)
    assert q["reset_grf_per_foot_bw"][0] == pytest.approx(q["reset_grf_per_foot_bw_opensim"], rel=2e-3)
    assert q["reset_grf_per_foot_bw"][1] == pytest.approx(q["reset_grf_per_foot_bw_opensim"], rel=2e-3)
    assert q["reset_heel_force_n"] == pytest.approx(q["reset_heel_force_n_opensim"], rel=2e-3)
    assert q["reset_toes_force_n"] == pytest.approx(q["reset_toes_force_n_opensim"], rel=2e-3)


@pytest.mark.slow
def test_mjx_replay_meets_the_target_and_agrees_with_native(mjx_replays, native_replays, rollouts):
    mjx_coords, _ = mjx_replays
    errors = fidelity.replay_errors(mjx_coords, rollouts)
    assert np.mean([e["ratio"] for e in errors.values()]) <= TARGETS["mean_replay_ratio"]
    native, _ = native_replays
    angles = [COORDINATES.index(c) for c in fidelity.ANGLE_COORDINATES]
    for pattern, q in mjx_coords.items():
        diff = np.degrees(np.abs(q[:, angles] - native[pattern][:, angles])).max()
        assert diff < 1.0, (pattern, diff)  # float32 MJX vs float64 native over 0.5 s


@pytest.mark.slow
def test_compiled_step_has_no_lapack_calls(mjx_replays):
    """jaxlib 0.10.2's CPU deadlock is in its LAPACK Cholesky kernel: the step must not call it."""
    _, compiled = mjx_replays
    assert "lapack" not in compiled.as_text().lower()
    assert "custom_call_target" not in compiled.as_text()

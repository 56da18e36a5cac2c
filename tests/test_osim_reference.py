"""The NumPy OpenSim kinematics that the MJCF is fitted and tested against reproduces OpenSim."""

import numpy as np
import pytest

from envs.model.osim_reference import OsimModel, SimmSpline, load_reference

POSES = load_reference()["reference_kinematics_opensim_4_6"]["poses"]


@pytest.mark.parametrize("pose", list(POSES))
def test_lengths_and_moment_arms_equal_opensim(pose):
    osim = OsimModel()
    ref = POSES[pose]
    for muscle, length in ref["mtu_length"].items():
        assert osim.mtu_length(muscle, ref["coordinates_rad"]) == pytest.approx(length, abs=1e-12)
        for coord, arm in ref["moment_arms"][muscle].items():
            assert osim.moment_arm(muscle, coord, ref["coordinates_rad"]) == pytest.approx(arm, abs=1e-7)


def test_simm_spline_interpolates_and_extrapolates_linearly():
    x = [-2.0, -1.0, 0.0, 0.5, 2.0]
    y = [0.1, -0.3, 0.2, 0.4, -0.1]
    s = SimmSpline(x, y)
    assert [s(v) for v in x] == pytest.approx(y, abs=1e-12)
    slope = (s(2.0) - s(2.0 - 1e-7)) / 1e-7
    assert s(3.0) == pytest.approx(y[-1] + slope, rel=1e-5)
    two = SimmSpline([0.0, 1.0], [1.0, 3.0])
    assert two(0.25) == pytest.approx(1.5) and two(2.0) == pytest.approx(5.0)


def test_knee_translation_is_smooth():
    osim = OsimModel()
    knee = next(j for j in osim.joints if j.name == "knee_r")
    ty = knee.axes[4][3]
    qs = np.linspace(-2.0, 0.15, 200)
    values = np.array([ty(q) for q in qs])
    assert np.all(np.abs(np.diff(values, 2)) < 1e-4)

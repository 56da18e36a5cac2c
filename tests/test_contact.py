"""Hunt-Crossley contact and coordinate-limit forces against their formulas."""

import numpy as np
import pytest

from envs.contact import ContactParams, LimitParams, coordinate_limit_torque, hunt_crossley


@pytest.fixture(scope="module")
def contact(mj_model):
    return ContactParams.from_model(mj_model)


def _still(point):
    return np.zeros_like(point)


def test_normal_force_is_simbody_hertz(contact):
    depth = 0.02
    centers = np.zeros((6, 3))
    centers[:, 2] = contact.radius - depth
    f = hunt_crossley(centers, centers, _still, contact, np)
    k = 0.5 * 5e5 ** (2 / 3)
    expected = (4 / 3) * k * depth * np.sqrt(contact.radius * k * depth)
    assert f.normal == pytest.approx(expected)
    assert np.allclose(f.force[:, :2], 0.0)
    above = hunt_crossley(centers + np.array([0.0, 0.0, 0.1]), centers, _still, contact, np)
    assert np.all(above.normal == 0.0) and np.all(above.xfrc == 0.0)


def test_dissipation_and_friction(contact):
    centers = np.zeros((6, 3))
    centers[:, 2] = contact.radius - 0.02
    static = hunt_crossley(centers, centers, _still, contact, np).normal
    pressing = hunt_crossley(centers, centers, lambda p: np.tile([0.0, 0.0, -0.1], (6, 1)), contact, np)
    assert pressing.normal == pytest.approx(static * (1 + 1.5 * 1.0 * 0.1))
    slow = hunt_crossley(centers, centers, lambda p: np.tile([0.05, 0.0, 0.0], (6, 1)), contact, np)
    fast = hunt_crossley(centers, centers, lambda p: np.tile([1.0, 0.0, 0.0], (6, 1)), contact, np)
    assert slow.force[:, 0] == pytest.approx(-0.8 * static * 0.5)  # regularised: v / v_t = 0.5
    assert fast.force[:, 0] == pytest.approx(-0.8 * static)  # Coulomb above v_t


def test_implicit_friction_is_bounded_and_vanishes_for_heavy_bodies(contact):
    centers = np.zeros((6, 3))
    centers[:, 2] = contact.radius - 0.02
    slip = lambda p: np.tile([0.05, 0.0, 0.0], (6, 1))  # noqa: E731
    explicit = hunt_crossley(centers, centers, slip, contact, np).force[:, 0]
    heavy = hunt_crossley(centers, centers, slip, contact, np, mobility=np.zeros((6, 2, 2)), dt=1e-3).force[:, 0]
    light = hunt_crossley(centers, centers, slip, contact, np, mobility=np.tile(np.eye(2) * 10.0, (6, 1, 1)), dt=1e-3)
    assert heavy == pytest.approx(explicit)
    assert np.all(np.abs(light.force[:, 0]) < np.abs(explicit))
    # the friction impulse over one step cannot reverse the slip of a light foot
    assert np.all(np.abs(light.force[:, 0]) * 1e-3 * 10.0 < 0.05)


def test_coordinate_limit_force(mj_model):
    p = LimitParams.from_model(mj_model)
    names = [mj_model.joint(int(mj_model.dof_jntid[d])).name for d in p.dof]
    assert sorted(names) == sorted(
        ["hip_flexion_r", "hip_flexion_l", "knee_angle_r", "knee_angle_l",
         "ankle_angle_r", "ankle_angle_l", "hip_adduction_r", "hip_adduction_l"]
    )  # fmt: skip
    mid = 0.5 * (p.lower + p.upper)
    assert np.all(coordinate_limit_torque(mid, np.zeros_like(mid), p, np) == 0.0)
    beyond = p.upper + p.transition  # ramp fully on
    tau = coordinate_limit_torque(beyond, np.zeros_like(mid), p, np)
    assert tau == pytest.approx(-p.upper_stiffness * p.transition)
    assert np.all(p.upper_stiffness == pytest.approx(20.0 * 180.0 / np.pi))
    below = coordinate_limit_torque(p.lower - p.transition, np.ones_like(mid), p, np)
    assert below == pytest.approx(p.lower_stiffness * p.transition - p.damping)

"""OpenSim's foot-ground contact and coordinate-limit forces, for NumPy and JAX alike.

- Hunt-Crossley sphere-plane contact as Simbody's ``HuntCrossleyForce`` computes it: normal force
  (4/3) k d sqrt(R k d) (1 + 1.5 c d_dot) with k = E^(2/3)/2, friction mu f min(v_slip / v_t, 1)
  against the slip direction (``formulas.hunt_crossley_simbody`` of the model data).
  Below the transition velocity that friction is a viscous damper of gain mu f / v_t (8 f per
  m/s), far too stiff for an explicit 1 ms step on a 1.5 kg foot, so it is integrated linearly
  implicitly: each sphere's friction is divided by (I + dt K_foot T), T the sphere's tangential
  mobility (J M^-1 J^T, from the mass matrix) and K_foot the summed friction gain of its foot.
  This is stable at any gain and converges to Simbody's law as dt -> 0.
- ``CoordinateLimitForce``: stiffness ramped in by a quintic smoothstep over the transition
  width beyond each limit, with damping scaled by the same ramp.

Parameters live in the MJCF (site and joint ``user`` fields, ``envs.model.build_mjcf``).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from envs.model.build_mjcf import CONTACT_USER_FIELDS, LIMIT_USER_FIELDS

CONTACT_SPHERES = ("r_heel", "r_toe1", "r_toe2", "l_heel", "l_toe1", "l_toe2")


class ContactParams(NamedTuple):
    site_id: Any  # [n_spheres] int
    body_id: Any  # [n_spheres] int
    radius: Any
    stiffness: Any  # k = E^(2/3) / 2 (both surfaces share E)
    dissipation: Any
    static_friction: Any
    dynamic_friction: Any
    viscous_friction: Any
    transition_velocity: Any
    foot: Any  # [n_spheres] 0 = right, 1 = left

    @classmethod
    def from_model(cls, mj_model) -> ContactParams:
        ids = np.array([mj_model.site(name).id for name in CONTACT_SPHERES])
        user = np.asarray(mj_model.site_user[ids], dtype=np.float64)
        f = {k: user[:, i] for i, k in enumerate(CONTACT_USER_FIELDS)}
        return cls(
            site_id=ids,
            body_id=np.asarray(mj_model.site_bodyid[ids]),
            radius=np.asarray(mj_model.site_size[ids, 0], dtype=np.float64),
            stiffness=0.5 * f["stiffness"] ** (2.0 / 3.0),
            dissipation=f["dissipation"],
            static_friction=f["static_friction"],
            dynamic_friction=f["dynamic_friction"],
            viscous_friction=f["viscous_friction"],
            transition_velocity=f["transition_velocity"],
            foot=np.array([0 if n.startswith("r_") else 1 for n in CONTACT_SPHERES]),
        )


class LimitParams(NamedTuple):
    dof: Any  # [n_limits] int: dof (and qpos) address of each limited hinge
    lower: Any
    upper: Any
    lower_stiffness: Any
    upper_stiffness: Any
    damping: Any
    transition: Any

    @classmethod
    def from_model(cls, mj_model) -> LimitParams:
        user = np.asarray(mj_model.jnt_user, dtype=np.float64)
        joints = np.flatnonzero(user[:, 0] > 0.5)
        if np.any(mj_model.jnt_qposadr[joints] != mj_model.jnt_dofadr[joints]):
            raise ValueError("coordinate limits assume qpos and dof addresses coincide (no free/ball joints)")
        fields = [user[joints, 1 + i] for i in range(len(LIMIT_USER_FIELDS))]
        return cls(np.asarray(mj_model.jnt_dofadr[joints]), *fields)


class ContactForces(NamedTuple):
    xfrc: Any  # [n_spheres, 6] force and torque about each sphere body's COM (world frame)
    force: Any  # [n_spheres, 3] force on each sphere's body, world frame
    normal: Any  # [n_spheres] normal force magnitude


def smoothstep(x, xp):
    x = xp.clip(x, 0.0, 1.0)
    return x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)


def coordinate_limit_torque(q, qdot, p: LimitParams, xp):
    """Generalised forces of OpenSim's CoordinateLimitForce for the limited coordinates."""
    k_up = p.upper_stiffness * smoothstep((q - p.upper) / p.transition, xp)
    k_lo = p.lower_stiffness * smoothstep((p.lower - q) / p.transition, xp)
    ramp = k_up / p.upper_stiffness + k_lo / p.lower_stiffness
    return -k_up * (q - p.upper) + k_lo * (p.lower - q) - p.damping * ramp * qdot


def contact_point(center, p: ContactParams, xp):
    """Contact point of each sphere (middle of the overlap with the floor) and its depth."""
    depth = p.radius - center[:, 2]
    point = center - xp.asarray([0.0, 0.0, 1.0]) * (p.radius - 0.5 * xp.maximum(depth, 0.0))[:, None]
    return point, depth


def tangential_mobility(cdof, point, origin, dof_mask, solve_m, xp):
    """[n, 2, 2] J_t M^-1 J_t^T of each contact point in the floor plane (world x, y).

    cdof: [nv, 6] (rotation, translation) motion of each dof; origin: [n, 3] the reference point
    of cdof (subtree COM of the root body); dof_mask: [n, nv] dofs that move each sphere's body;
    solve_m: callable x [k, nv] -> M^-1 x.
    """
    offset = point - origin
    jac = cdof[None, :, 3:5] + xp.cross(cdof[None, :, :3], offset[:, None, :])[..., :2]  # [n, nv, 2]
    jac_t = xp.swapaxes(jac * dof_mask[:, :, None], 1, 2)  # [n, 2, nv]
    n, _, nv = jac_t.shape
    w = solve_m(xp.reshape(jac_t, (2 * n, nv)))
    return jac_t @ xp.swapaxes(xp.reshape(w, (n, 2, nv)), 1, 2)


def hunt_crossley(center, body_com, body_vel, p: ContactParams, xp, mobility=None, dt=0.0) -> ContactForces:
    """Sphere-vs-floor (world z = 0) Hunt-Crossley forces.

    center: [n, 3] sphere centres; body_com: [n, 3] COM of each sphere's body; body_vel:
    callable(point [n, 3]) -> velocity [n, 3] of that point on each sphere's body; mobility
    (optional): [n, 2, 2] tangential mobility of the contact points, for implicit friction over dt.
    """
    normal = xp.asarray([0.0, 0.0, 1.0])
    point, depth = contact_point(center, p, xp)
    in_contact = depth > 0.0
    depth = xp.maximum(depth, 0.0)
    vel = body_vel(point)
    v_normal = vel[:, 2]
    f_hertz = (4.0 / 3.0) * p.stiffness * depth * xp.sqrt(p.radius * p.stiffness * depth)
    f_n = xp.maximum(f_hertz * (1.0 + 1.5 * p.dissipation * (-v_normal)), 0.0)
    f_n = xp.where(in_contact, f_n, 0.0)
    slip = vel - v_normal[:, None] * normal
    slip_speed = xp.sqrt(xp.sum(slip**2, axis=-1) + 1e-24)
    v_rel = slip_speed / p.transition_velocity
    mu = p.dynamic_friction + 2.0 * (p.static_friction - p.dynamic_friction) / (1.0 + v_rel**2)
    f_t = f_n * (xp.minimum(v_rel, 1.0) * mu + p.viscous_friction * slip_speed)
    gain = f_t / slip_speed  # friction = -gain * slip
    friction = -gain[:, None] * slip
    if mobility is not None:
        foot_gain = (gain[:, None] * (p.foot[:, None] == p.foot[None, :])).sum(0)  # [n] summed per foot
        a = xp.eye(2) + (dt * foot_gain)[:, None, None] * mobility
        det = a[:, 0, 0] * a[:, 1, 1] - a[:, 0, 1] * a[:, 1, 0]
        fx, fy = friction[:, 0], friction[:, 1]
        fx, fy = (a[:, 1, 1] * fx - a[:, 0, 1] * fy) / det, (a[:, 0, 0] * fy - a[:, 1, 0] * fx) / det
        friction = xp.stack([fx, fy, friction[:, 2]], axis=-1)
    force = f_n[:, None] * normal + friction
    torque = xp.cross(point - body_com, force)
    return ContactForces(xp.concatenate([force, torque], axis=-1), force, f_n)

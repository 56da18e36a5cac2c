"""The leg's physics step: MuJoCo multibody dynamics plus OpenSim's force laws.

One physics step (``sim_dt``, 1 ms by default) is MuJoCo's position and velocity stages, then
the forces MuJoCo cannot express itself, then MuJoCo's actuation, acceleration and semi-implicit
Euler stages (``mj_step1`` / forces / ``mj_step2`` in C; in MJX the same split of ``mjx.step``,
with the position and velocity stages run at the end of each step so a state's data is always
current and nothing runs them twice):
- muscle tension from the Thelen 2003 compliant-tendon model (``envs.muscles``), applied through
  the spatial tendons' force actuators;
- Hunt-Crossley foot contact (``envs.contact``) as external forces on the foot bodies;
- OpenSim's coordinate-limit forces as generalised forces.
The model has no MuJoCo contacts or limits, hence no constraint solve.

``LegPhysics`` is the MJX (JAX) implementation used by the environment; ``NativeLegPhysics`` runs
the same laws with MuJoCo's C library and NumPy, as a reference and speed baseline.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct
from mujoco import mjx
from mujoco.mjx._src.smooth import solve_m as mjx_solve_m  # sparse LDL back-substitution, no LAPACK

from envs.contact import (
    ContactForces,
    ContactParams,
    LimitParams,
    contact_point,
    coordinate_limit_torque,
    hunt_crossley,
    tangential_mobility,
)
from envs.leg_model import load_mj_model
from envs.muscles import (
    FiberState,
    MuscleState,
    ThelenParams,
    activation_step,
    equilibrium_fiber_length,
    fiber_state,
    fiber_step,
)


class ForceLawParams(NamedTuple):
    """Everything the force laws need from the model, as arrays of one namespace."""

    muscle: ThelenParams
    contact: ContactParams
    limits: LimitParams
    sphere_to_body: Any  # [n_spheres, nbody] one-hot
    limit_to_dof: Any  # [n_limits, nv] one-hot
    sphere_root_body: Any  # [n_spheres] root body id of each sphere's body (for cvel)
    sphere_dof_mask: Any  # [n_spheres, nv] 1 where the dof moves the sphere's body

    @classmethod
    def from_model(cls, mj_model: mujoco.MjModel) -> ForceLawParams:
        contact = ContactParams.from_model(mj_model)
        limits = LimitParams.from_model(mj_model)
        return cls(
            muscle=ThelenParams.from_model(mj_model),
            contact=contact,
            limits=limits,
            sphere_to_body=np.eye(mj_model.nbody)[contact.body_id],
            limit_to_dof=np.eye(mj_model.nv)[limits.dof],
            sphere_root_body=np.asarray(mj_model.body_rootid[contact.body_id]),
            sphere_dof_mask=_dof_mask(mj_model, contact.body_id),
        )

    def to(self, xp, dtype=None) -> ForceLawParams:
        """The same parameters as arrays of ``xp`` (integer index arrays stay NumPy)."""

        def convert(v):
            v = np.asarray(v)
            return v if v.dtype.kind in "iu" else xp.asarray(v, dtype=dtype)

        return jax.tree.map(convert, self)


def _dof_mask(mj_model: mujoco.MjModel, bodies) -> np.ndarray:
    """[len(bodies), nv]: 1.0 where a dof belongs to the body or one of its ancestors."""
    mask = np.zeros((len(bodies), mj_model.nv))
    for i, b in enumerate(bodies):
        while b > 0:
            adr, num = mj_model.body_dofadr[b], mj_model.body_dofnum[b]
            mask[i, adr : adr + num] = 1.0
            b = mj_model.body_parentid[b]
    return mask


class Kinematics(NamedTuple):
    """The position/velocity-stage quantities the force laws read (either backend)."""

    qpos: Any
    qvel: Any
    ten_length: Any
    ten_velocity: Any
    site_xpos: Any
    xipos: Any
    cvel: Any
    subtree_com: Any
    cdof: Any


class Forces(NamedTuple):
    tension: Any  # [n_muscles] N, tendon tension (the actuators' ctrl)
    xfrc_applied: Any  # [nbody, 6]
    qfrc_applied: Any  # [nv]
    muscle: MuscleState  # state after this step
    fiber: FiberState  # at the start of this step
    contact: ContactForces


def force_laws(params: ForceLawParams, kin: Kinematics, muscle: MuscleState, excitation, dt, xp, solve_m) -> Forces:
    """Muscle, contact and limit forces at the current state; advances the muscle state by dt.

    solve_m: callable x [k, nv] -> M^-1 x at the current state (for implicit contact friction).
    """
    mp = params.muscle
    fiber = fiber_state(muscle.fiber_length, kin.ten_length, muscle.activation, mp, xp)
    next_fiber = fiber_step(muscle, kin.ten_length, kin.ten_velocity, dt, mp, xp).fiber_length
    next_activation = activation_step(muscle.activation, excitation, dt, mp, xp)

    cp = params.contact
    body = cp.body_id
    omega = kin.cvel[body, :3]
    lin = kin.cvel[body, 3:]
    origin = kin.subtree_com[params.sphere_root_body]

    def point_velocity(point):
        return lin + xp.cross(omega, point - origin)

    center = kin.site_xpos[cp.site_id]
    point, _ = contact_point(center, cp, xp)
    mobility = tangential_mobility(kin.cdof, point, origin, params.sphere_dof_mask, solve_m, xp)
    contact = hunt_crossley(center, kin.xipos[body], point_velocity, cp, xp, mobility=mobility, dt=dt)
    lp = params.limits
    limit_torque = coordinate_limit_torque(kin.qpos[lp.dof], kin.qvel[lp.dof], lp, xp)
    return Forces(
        tension=fiber.tendon_force,
        xfrc_applied=params.sphere_to_body.T @ contact.xfrc,
        qfrc_applied=params.limit_to_dof.T @ limit_torque,
        muscle=MuscleState(next_activation, next_fiber),
        fiber=fiber,
        contact=contact,
    )


@struct.dataclass
class LegState:
    """Physics state: MJX data plus the muscles' activation and fiber length.

    ``data``'s position/velocity quantities always belong to its qpos/qvel (``LegPhysics.forward``).
    """

    data: mjx.Data
    muscle: MuscleState


class StepInfo(NamedTuple):
    """Forces at a state, for observations and rewards (``LegPhysics.observe``)."""

    fiber: FiberState
    contact: ContactForces


class LegPhysics:
    """MJX physics of the 22-muscle leg; ``step`` is pure and jit/vmap friendly."""

    def __init__(self, mj_model: mujoco.MjModel | None = None, impl: str = "jax"):
        self.mj_model = mj_model if mj_model is not None else load_mj_model()
        self.mjx_model = mjx.put_model(self.mj_model, impl=impl)
        self.params = ForceLawParams.from_model(self.mj_model).to(jnp)
        self.sim_dt = float(self.mj_model.opt.timestep)

    def init(self, qpos, qvel=None, activation=0.05) -> LegState:
        """State at qpos and qvel (default: at rest), muscles in static equilibrium at ``activation``
        (fiber velocities 0; OpenSim's equilibrium too where no muscle-tendon length changes)."""
        m = self.mjx_model
        qvel = jnp.zeros(m.nv) if qvel is None else jnp.asarray(qvel)
        d = self.forward(mjx.make_data(m).replace(qpos=jnp.asarray(qpos), qvel=qvel))
        a = jnp.broadcast_to(jnp.asarray(activation, dtype=d.qpos.dtype), (m.nu,))
        fiber = equilibrium_fiber_length(d.ten_length, a, self.params.muscle, jnp)
        return LegState(d, MuscleState(a, fiber))

    def forward(self, d: mjx.Data) -> mjx.Data:
        """MuJoCo's position and velocity stages: bring xpos, ten_length, cvel, ... up to date.

        ``init`` and ``substep`` keep a LegState's data current; call this after editing its
        qpos or qvel by hand.
        """
        return mjx.fwd_velocity(self.mjx_model, mjx.fwd_position(self.mjx_model, d))

    def kinematics(self, d: mjx.Data) -> Kinematics:
        return Kinematics(
            d.qpos, d.qvel, d.ten_length, d._impl.ten_velocity, d.site_xpos, d.xipos, d.cvel, d.subtree_com, d.cdof
        )

    def _forces(self, state: LegState, excitation, params: ForceLawParams | None = None) -> Forces:
        d = state.data
        solve = jax.vmap(lambda x: mjx_solve_m(self.mjx_model, d, x))
        params = self.params if params is None else params
        return force_laws(params, self.kinematics(d), state.muscle, excitation, self.sim_dt, jnp, solve)

    def substep(self, state: LegState, excitation, qfrc_extra=None, params: ForceLawParams | None = None) -> LegState:
        """One physics step: forces at the state, MuJoCo's acceleration and Euler stages, then the
        position and velocity stages of the new state (so its data is current). ``qfrc_extra``
        [nv]: generalised forces added to the force laws' (an exoskeleton's joint torques);
        ``params``: force-law parameters other than ``self.params`` (an episode's randomised muscles)."""
        m = self.mjx_model
        f = self._forces(state, excitation, params)
        qfrc = f.qfrc_applied if qfrc_extra is None else f.qfrc_applied + qfrc_extra
        d = state.data.replace(ctrl=f.tension, xfrc_applied=f.xfrc_applied, qfrc_applied=qfrc)
        d = mjx.fwd_acceleration(m, mjx.fwd_actuation(m, d))
        d = mjx.euler(m, d.replace(qacc=d.qacc_smooth))
        return LegState(self.forward(d), f.muscle)

    def observe(self, state: LegState) -> StepInfo:
        """Muscle and contact forces at the state, without advancing it: the contact forces are
        those the next physics step applies (friction with its implicit factor over sim_dt)."""
        f = self._forces(state, state.muscle.activation)
        return StepInfo(f.fiber, f.contact)

    def step(self, state: LegState, excitation, n_substeps: int, qfrc_extra=None,
             params: ForceLawParams | None = None) -> LegState:  # fmt: skip
        """Hold ``excitation`` (and ``qfrc_extra``) for ``n_substeps`` physics steps (one control step)."""

        def body(s, _):
            return self.substep(s, excitation, qfrc_extra, params), None

        return jax.lax.scan(body, state, None, length=n_substeps)[0]


class NativeLegPhysics:
    """The same physics with MuJoCo's C library and NumPy force laws (float64), one model."""

    def __init__(self, mj_model: mujoco.MjModel | None = None):
        self.mj_model = mj_model if mj_model is not None else load_mj_model()
        self.data = mujoco.MjData(self.mj_model)
        self.params = ForceLawParams.from_model(self.mj_model).to(np)
        self.sim_dt = float(self.mj_model.opt.timestep)
        self.muscle: MuscleState | None = None

    def reset(self, qpos, qvel=None, activation=0.05) -> None:
        m, d = self.mj_model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[:] = qpos
        d.qvel[:] = 0.0 if qvel is None else qvel
        mujoco.mj_fwdPosition(m, d)
        a = np.full(m.nu, float(activation))
        self.muscle = MuscleState(a, equilibrium_fiber_length(d.ten_length.copy(), a, self.params.muscle, np))

    def kinematics(self) -> Kinematics:
        d = self.data
        return Kinematics(
            d.qpos, d.qvel, d.ten_length, d.ten_velocity, d.site_xpos, d.xipos, d.cvel, d.subtree_com, d.cdof
        )

    def solve_m(self, x: np.ndarray) -> np.ndarray:
        out = np.empty_like(x)
        mujoco.mj_solveM(self.mj_model, self.data, out, np.ascontiguousarray(x))
        return out

    def contact_forces(self) -> ContactForces:
        """Contact forces the next physics step applies (runs MuJoCo's position and velocity stages)."""
        mujoco.mj_fwdPosition(self.mj_model, self.data)
        mujoco.mj_fwdVelocity(self.mj_model, self.data)
        a = self.muscle.activation
        return force_laws(self.params, self.kinematics(), self.muscle, a, self.sim_dt, np, self.solve_m).contact

    def substep(self, excitation) -> StepInfo:
        m, d = self.mj_model, self.data
        mujoco.mj_step1(m, d)
        excitation = np.asarray(excitation, dtype=np.float64)
        f = force_laws(self.params, self.kinematics(), self.muscle, excitation, self.sim_dt, np, self.solve_m)
        d.ctrl[:] = f.tension
        d.xfrc_applied[:] = f.xfrc_applied
        d.qfrc_applied[:] = f.qfrc_applied
        mujoco.mj_step2(m, d)
        self.muscle = f.muscle
        return StepInfo(f.fiber, f.contact)

    def step(self, excitation, n_substeps: int) -> StepInfo:
        info = None
        for _ in range(n_substeps):
            info = self.substep(excitation)
        return info

"""Thelen 2003 muscle with a compliant tendon, as OpenSim's ``Thelen2003Muscle`` computes it.

Every function takes an array namespace ``xp`` (``jax.numpy`` in the simulator, ``numpy`` for the
native-MuJoCo reference path), so one implementation serves both. Curves and constants follow
opensim-core ``OpenSim/Actuators/Thelen2003Muscle.cpp`` (OpenSim 4.x); the parameters come from
the actuator ``user`` fields of the MJCF (see ``envs.model.build_mjcf.MUSCLE_USER_FIELDS``).

State per muscle: activation ``a`` and fiber length ``l`` (m). Inputs: excitation ``u`` and the
musculotendon length and lengthening velocity from MuJoCo's spatial tendon. Output: the tendon
tension in N that the MJCF's force actuators apply along the tendon.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from envs.model.build_mjcf import MUSCLE_USER_FIELDS

TENDON_TOE_FORCE = 0.33  # normalised tendon force at the end of the toe region
TENDON_TOE_SHAPE = 3.0  # kToe


class ThelenParams(NamedTuple):
    """Per-muscle parameters, each an array of shape [n_muscles] (SI units, angles in rad)."""

    max_isometric_force: Any
    optimal_fiber_length: Any
    tendon_slack_length: Any
    pennation_angle_at_optimal: Any
    max_contraction_velocity: Any  # optimal fiber lengths per second
    FmaxTendonStrain: Any
    FmaxMuscleStrain: Any
    KshapePassive: Any
    KshapeActive: Any
    Af: Any
    Flen: Any
    fv_linear_extrap_threshold: Any
    maximum_pennation_angle: Any
    activation_time_constant: Any
    deactivation_time_constant: Any
    minimum_activation: Any
    default_activation: Any
    minimum_fiber_length: Any
    parallelogram_height: Any

    @classmethod
    def from_model(cls, mj_model) -> ThelenParams:
        """Read the parameters from the actuator user fields of the leg MJCF."""
        user = np.asarray(mj_model.actuator_user, dtype=np.float64)
        if user.shape[1] < len(MUSCLE_USER_FIELDS):
            raise ValueError(
                f"actuator user fields hold {user.shape[1]} values, the Thelen model needs "
                f"{len(MUSCLE_USER_FIELDS)} ({', '.join(MUSCLE_USER_FIELDS)})"
            )
        return cls(*(user[:, i] for i in range(len(MUSCLE_USER_FIELDS))))

    def astype(self, xp, dtype=None) -> ThelenParams:
        return ThelenParams(*(xp.asarray(v, dtype=dtype) for v in self))


class MuscleState(NamedTuple):
    activation: Any  # [..., n_muscles]
    fiber_length: Any  # [..., n_muscles], m


class FiberState(NamedTuple):
    """What OpenSim reports per muscle (and L2M2019 observes)."""

    tendon_force: Any  # N, along the tendon
    fiber_force: Any  # N, along the fiber (active + passive)
    fiber_length: Any  # m
    fiber_velocity: Any  # m/s
    cos_pennation: Any


def active_force_length(lN, p: ThelenParams, xp):
    return xp.exp(-((lN - 1.0) ** 2) / p.KshapeActive)


def passive_force_length(lN, p: ThelenParams, xp):
    strain = xp.maximum(lN - 1.0, 0.0)
    return (xp.exp(p.KshapePassive * strain / p.FmaxMuscleStrain) - 1.0) / (xp.exp(p.KshapePassive) - 1.0)


def tendon_force_length(strain, p: ThelenParams, xp):
    """Normalised tendon force: exponential toe region, then linear (Thelen 2003)."""
    e0 = p.FmaxTendonStrain
    k_toe = TENDON_TOE_SHAPE
    exp_k = np.exp(k_toe)
    e_toe = 99.0 * e0 * exp_k / (166.0 * exp_k - 67.0)
    k_lin = 0.67 / (e0 - e_toe)
    toe = TENDON_TOE_FORCE / (exp_k - 1.0) * (xp.exp(k_toe * xp.minimum(strain, e_toe) / e_toe) - 1.0)
    linear = k_lin * (strain - e_toe) + TENDON_TOE_FORCE
    return xp.where(strain <= 0.0, 0.0, xp.where(strain <= e_toe, toe, linear))


def cos_pennation(fiber_length, p: ThelenParams, xp):
    """Fixed-width pennation: h = lopt sin(phi0) stays constant."""
    l = xp.maximum(fiber_length, p.minimum_fiber_length)
    sin_phi = xp.minimum(p.parallelogram_height / l, np.sin(np.pi / 2 - 1e-6))
    return xp.sqrt(1.0 - sin_phi**2)


def _dlceN(a, afl, fm, p: ThelenParams, xp):
    """Thelen 2003 eqs. 6-7 inverted: normalised fiber velocity (units of vmax) for force fm."""
    af, flen = p.Af, p.Flen
    c = 0.25 + 0.75 * a
    k_ecc = (2.0 + 2.0 / af) / (flen - 1.0)
    fm_ecc = p.fv_linear_extrap_threshold * afl * flen

    def velocity(f):
        b = xp.where(f <= afl, afl + f / af, k_ecc * (afl * flen - f))
        return c * (f - afl) / b

    def slope(f):
        b = xp.where(f <= afl, afl + f / af, k_ecc * (afl * flen - f))
        db = xp.where(f <= afl, 1.0 / af, -k_ecc)
        return c * (b - (f - afl) * db) / (b * b)

    inside = (fm > 0.0) & (fm < fm_ecc)
    fm0 = xp.where(fm <= 0.0, 0.0, fm_ecc)
    extrapolated = velocity(fm0) + slope(fm0) * (fm - fm0)
    return xp.where(inside, velocity(xp.where(inside, fm, afl)), extrapolated)


def fiber_state(fiber_length, mtu_length, activation, p: ThelenParams, xp) -> FiberState:
    """Tendon force and the fiber velocity that balances it (OpenSim's compliant-tendon Thelen)."""
    lopt = p.optimal_fiber_length
    l = xp.maximum(fiber_length, p.minimum_fiber_length)
    cos_phi = cos_pennation(l, p, xp)
    tendon_length = mtu_length - l * cos_phi
    fse = tendon_force_length(tendon_length / p.tendon_slack_length - 1.0, p, xp)
    lN = l / lopt
    fal = active_force_length(lN, p, xp)
    fpe = passive_force_length(lN, p, xp)
    a = xp.clip(activation, p.minimum_activation, 1.0)
    afl = a * fal
    fm = fse / cos_phi - fpe  # active fiber force demanded by the tendon, normalised
    velocity = _dlceN(a, afl, fm, p, xp) * p.max_contraction_velocity * lopt
    at_min = (fiber_length <= p.minimum_fiber_length) & (velocity < 0.0)
    velocity = xp.where(at_min, 0.0, velocity)
    fmax = p.max_isometric_force
    return FiberState(fse * fmax, (fm + fpe) * fmax, l, velocity, cos_phi)


def activation_step(activation, excitation, dt, p: ThelenParams, xp):
    """First-order Thelen activation dynamics, exact over dt for the time constant at a."""
    a = xp.clip(activation, p.minimum_activation, 1.0)
    u = xp.clip(excitation, p.minimum_activation, 1.0)
    tau = xp.where(u > a, p.activation_time_constant * (0.5 + 1.5 * a), p.deactivation_time_constant / (0.5 + 1.5 * a))
    return u + (a - u) * xp.exp(-dt / tau)


def fiber_step(state: MuscleState, mtu_length, mtu_velocity, dt, p: ThelenParams, xp) -> MuscleState:
    """Advance fiber length by one linearly implicit Euler step (stable for stiff tendons)."""
    mtu_next = mtu_length + dt * mtu_velocity
    l = state.fiber_length
    eps = 1e-4 * p.optimal_fiber_length
    v = fiber_state(l, mtu_next, state.activation, p, xp).fiber_velocity
    v_eps = fiber_state(l + eps, mtu_next, state.activation, p, xp).fiber_velocity
    dv_dl = xp.minimum((v_eps - v) / eps, 0.0)  # the fiber ODE is stable: keep the slope <= 0
    l_next = l + dt * v / (1.0 - dt * dv_dl)
    return MuscleState(state.activation, xp.clip(l_next, p.minimum_fiber_length, mtu_next))


def equilibrium_fiber_length(mtu_length, activation, p: ThelenParams, xp, iterations: int = 60):
    """Fiber length at static equilibrium (zero fiber velocity), by bisection.

    Solves fse(l_T) = (a fal(l) + fpe(l)) cos(phi(l)), what OpenSim's equilibrateMuscles does.
    """
    a = xp.clip(activation, p.minimum_activation, 1.0)

    def residual(l):
        cos_phi = cos_pennation(l, p, xp)
        fse = tendon_force_length((mtu_length - l * cos_phi) / p.tendon_slack_length - 1.0, p, xp)
        lN = l / p.optimal_fiber_length
        return fse - (a * active_force_length(lN, p, xp) + passive_force_length(lN, p, xp)) * cos_phi

    lo = xp.broadcast_to(xp.asarray(p.minimum_fiber_length), xp.shape(mtu_length)) + 0.0
    hi = xp.maximum(mtu_length, lo * 1.01) + 0.0
    for _ in range(iterations):  # fixed count: same graph under jit
        mid = 0.5 * (lo + hi)
        positive = residual(mid) > 0.0  # tendon too long: fiber must lengthen
        lo = xp.where(positive, mid, lo)
        hi = xp.where(positive, hi, mid)
    return 0.5 * (lo + hi)

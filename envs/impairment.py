"""A patient's leg (``envs.patient_config.PatientConfig``) on the MJX leg: weakened and slowed
muscles, delayed excitations and spasticity, applied by ``L2M2019Env``.

- Strength scales each muscle's maximum isometric force. Thelen's curves are normalised by it, so
  at any fiber length, velocity and activation the muscle's forces scale by it, and its static
  equilibrium (the reset state) is the healthy one's.
- The activation time scale multiplies both of Thelen's time constants.
- The delay holds each muscle's excitation for k control steps in a buffer in the env state
  (``info["excitation_history"]``, the last ``max(k)`` commands, newest first; at reset every entry
  is the reset activation).
- Spasticity adds gain x max(0, v / lopt - threshold) to the delayed excitation, on the fiber
  velocity the state's observation reports, then the sum is clipped to [0, 1].

Per-muscle arrays are in the action order (``patient_config.MUSCLE_LABELS``, right leg then left).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from envs.muscles import ThelenParams
from envs.patient_config import PatientConfig


class Impairment(NamedTuple):
    """A patient's per-muscle values (action order, NumPy: static under jit)."""

    strength: np.ndarray  # [22] Fmax scale
    time_scale: np.ndarray  # [22] activation / deactivation time constant scale
    delay: np.ndarray  # [22] int, control steps
    spasticity_gain: np.ndarray  # [22]
    spasticity_threshold: float  # lopt/s

    @classmethod
    def from_config(cls, patient: PatientConfig) -> Impairment:
        return cls(patient.strength_scale(), patient.time_constant_scale(), patient.delay_steps(),
                   patient.spasticity_gains(), float(patient.spasticity_threshold))  # fmt: skip

    @property
    def history_length(self) -> int:
        return int(self.delay.max())

    @property
    def spastic(self) -> bool:
        return bool(np.any(self.spasticity_gain > 0))


def muscle_params(params: ThelenParams, impairment: Impairment, action_to_muscle: np.ndarray) -> ThelenParams:
    """The patient's Thelen parameters (actuator order; ``action_to_muscle``: the action index of
    each actuator): Fmax and both time constants scaled."""
    strength = jnp.asarray(impairment.strength[action_to_muscle], params.max_isometric_force.dtype)
    time_scale = jnp.asarray(impairment.time_scale[action_to_muscle], params.activation_time_constant.dtype)
    return params._replace(
        max_isometric_force=params.max_isometric_force * strength,
        activation_time_constant=params.activation_time_constant * time_scale,
        deactivation_time_constant=params.deactivation_time_constant * time_scale,
    )


def delayed_excitation(history: jnp.ndarray, excitation: jnp.ndarray, delay: np.ndarray):
    """(what each muscle receives, the new history): muscle i gets the command of ``delay[i]``
    steps ago; ``history`` [max delay, 22] holds the last commands, newest first."""
    full = jnp.concatenate([excitation[None], history])
    return full[delay, np.arange(excitation.shape[-1])], full[:-1]


def spastic_excitation(excitation: jnp.ndarray, fiber_velocity: jnp.ndarray, impairment: Impairment):
    """``excitation`` plus the spastic stretch reflex on ``fiber_velocity`` (lopt/s, lengthening
    positive), clipped to [0, 1]."""
    reflex = impairment.spasticity_gain * jnp.maximum(fiber_velocity - impairment.spasticity_threshold, 0.0)
    return jnp.clip(excitation + reflex, 0.0, 1.0)


def muscle_volumes(params: ThelenParams, healthy_fmax) -> jnp.ndarray:
    """[muscles] each muscle's volume as a share of the healthy leg's total (volume ~ Fmax x lopt)."""
    healthy = jnp.sum(healthy_fmax * params.optimal_fiber_length)
    return params.max_isometric_force * params.optimal_fiber_length / healthy

"""The pendulum env's config, free of JAX and MuJoCo (as ``envs.l2m2019_config``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from envs.config_utils import replace_fields


@dataclass(frozen=True)
class PendulumConfig:
    max_torque: float = 2.0  # N m, the action bound
    max_speed: float = 8.0  # rad/s, angular speed clip
    ctrl_dt: float = 0.05  # s per step
    gravity: float = 10.0  # m/s^2
    mass: float = 1.0  # kg
    length: float = 1.0  # m
    episode_steps: int = 200  # truncation (Gym's TimeLimit)

    def replace(self, **overrides: Any) -> PendulumConfig:
        return replace_fields(self, overrides)


def default_config() -> PendulumConfig:
    return PendulumConfig()

"""MJX environments of atsd3-jax: the L2M2019 22-muscle leg model, its physics and envs."""

from __future__ import annotations

import importlib
import os
import sys
from typing import Any

# MuJoCo reads MUJOCO_GL once, at import. Without a display its default (GLFW) cannot render;
# EGL renders offscreen (also in software, through Mesa). See atsd3_jax.analysis.render.
if "mujoco" not in sys.modules and sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")

from envs import quiet_mjx
from envs.leg_model import COORDINATES, MUSCLES, coordinates_to_qpos, load_mj_model

# before anything imports mujoco.mjx (the env, brax, a notebook): its Warp backend's import messages go
quiet_mjx.install()

# name: (env module, env class, config module). A config module holds the env's config dataclass
# (``default_config``, optionally ``validate_config``) and imports neither JAX nor MuJoCo.
_REGISTRY = {
    "l2m2019": ("envs.l2m2019", "L2M2019Env", "envs.l2m2019_config"),
    "pendulum": ("envs.pendulum", "PendulumEnv", "envs.pendulum_config"),  # small, fast task for learner tests
}
ALL_ENVS = tuple(_REGISTRY)


def _entry(name: str) -> tuple[str, str, str]:
    if name not in _REGISTRY:
        raise KeyError(f"unknown env {name!r}; available: {', '.join(ALL_ENVS)}")
    return _REGISTRY[name]


def get_default_config(name: str):
    """The default config (a frozen dataclass) of a registered env."""
    return importlib.import_module(_entry(name)[2]).default_config()


def validate_config(name: str, config) -> None:
    """Check a registered env's config without building the env (its config module's ``validate_config``)."""
    module = importlib.import_module(_REGISTRY[name][2]) if name in _REGISTRY else None
    check = getattr(module, "validate_config", None)
    if check is not None:
        check(config)


def load(name: str, config_overrides: dict[str, Any] | None = None, config=None):
    """Build a registered env, e.g. ``envs.load("l2m2019", {"difficulty": 3})``, from its config dataclass
    (default: the env's default) with optional overrides."""
    module, cls, _ = _entry(name)
    return getattr(importlib.import_module(module), cls)(config=config, config_overrides=config_overrides)


__all__ = [
    "ALL_ENVS",
    "COORDINATES",
    "MUSCLES",
    "coordinates_to_qpos",
    "get_default_config",
    "load",
    "load_mj_model",
    "validate_config",
]

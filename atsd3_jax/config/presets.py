"""The presets the code runs by: read from the YAML presets (``configs/``), the single source.

``DEFAULT_RUN`` is ``configs/default.yaml`` (what ``atsd3 train`` runs with no --config),
``AT_SD3_RUN`` is ``configs/at_sd3.yaml`` without its env (the default on any env other than the
leg) and ``PRESET_TRAIN_SIZES`` its ``train`` section, which every algorithm preset shares. In a
source checkout the presets are ``configs/``; an installed wheel carries them as
``atsd3_jax/presets``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

# osim-rl examples/sim_L2M2019_controller1.py's initial pose with rightward speed 0 (osim-rl 3.0.11
# init_pose order: forward and rightward speed, pelvis height, trunk lean, then per leg (right,
# left) hip adduct, hip flex, knee extend, ankle flex).
OSIM_RL_INIT_POSE = (
    1.7, 0.0, 0.9023245653983966, 0.20123038812855829,
    0.0, -0.6952390849304798, -0.3231075259785814, 0.1709011708233401,
    0.0, -0.05282323914341899, -0.8041966456860847, -0.17453292519943295,
)  # fmt: skip

_PACKAGE = Path(__file__).resolve().parent.parent


def presets_dir() -> Path:
    """The folder of the YAML presets: the wheel's ``atsd3_jax/presets`` or the checkout's ``configs/``."""
    for folder in (_PACKAGE / "presets", _PACKAGE.parent / "configs"):
        if (folder / "default.yaml").is_file():
            return folder
    raise FileNotFoundError(
        f"the YAML presets are missing: neither {str(_PACKAGE / 'presets')!r} nor "
        f"{str(_PACKAGE.parent / 'configs')!r} holds default.yaml (reinstall atsd3-jax)"
    )


def flatten(mapping: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"agent": {"batch_size": 64}}`` -> ``{"agent.batch_size": 64}`` (the env's config stays nested)."""
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        if isinstance(value, dict):
            out.update(flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def read_preset(path: str | Path) -> dict[str, Any]:
    """A YAML preset's dotted keys (nested sections ``env_name``, ``env``, ``agent``, ``train``, ...)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"config file {str(path)!r} not found")
    loaded = yaml.safe_load(path.read_text())
    if loaded is not None and not isinstance(loaded, dict):
        raise ValueError(f"config file {str(path)!r} must hold a mapping of sections, got {type(loaded).__name__}")
    return flatten(loaded or {})


_AT_SD3 = read_preset(presets_dir() / "at_sd3.yaml")
DEFAULT_RUN: dict[str, Any] = read_preset(presets_dir() / "default.yaml")
AT_SD3_RUN: dict[str, Any] = {k: v for k, v in _AT_SD3.items() if k != "env_name"}
PRESET_TRAIN_SIZES: dict[str, Any] = {k: v for k, v in _AT_SD3.items() if k.startswith("train.")}


def default_run(env_name: str = "l2m2019") -> dict[str, Any]:
    """What the overrides apply to without --config: ``DEFAULT_RUN`` on the leg, ``AT_SD3_RUN``
    (AT_SD3 at the presets' sizes, no gait adjustment) on any other env."""
    return dict(DEFAULT_RUN if env_name == "l2m2019" else AT_SD3_RUN)

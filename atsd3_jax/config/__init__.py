"""The trainer's configuration: frozen dataclasses with dotted overrides and validation.

``Config`` holds the env's own config (``envs.get_default_config(env_name)``) and one section per
module: ``agent`` (``AgentConfig``: the learner, the reflex base), ``train`` (``TrainConfig``: the
loop), ``ppo`` and ``es``; each section checks its own keys. ``make_config({"agent.batch_size":
64, ...})`` builds one; unknown keys, wrong types and impossible values fail here, before anything
compiles, with a message naming the key. The presets are the YAML files of ``configs/``
(``atsd3_jax.config.presets``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import envs
from atsd3_jax.config.agent import (
    ALGORITHMS,
    BASE_CONTROLLERS,
    BC_LABELS,
    OFF_POLICY,
    PARAMS_DIR,
    REFLEX_PARAM_COUNT,
    RESIDUAL_SPACES,
    AgentConfig,
    shipped_params_path,
)
from atsd3_jax.config.es import ES_FITNESS, ESConfig
from atsd3_jax.config.ppo import PPOConfig
from atsd3_jax.config.presets import (
    AT_SD3_RUN,
    DEFAULT_RUN,
    OSIM_RL_INIT_POSE,
    PRESET_TRAIN_SIZES,
    default_run,
    flatten,
    read_preset,
)
from atsd3_jax.config.train import BEST_BY, WARMUP_ACTIONS, TrainConfig
from envs.config_utils import field_docs, replace_fields

__all__ = [
    "ALGORITHMS", "AT_SD3_RUN", "BASE_CONTROLLERS", "BC_LABELS", "BEST_BY", "DEFAULT_RUN", "ES_FITNESS",
    "OFF_POLICY", "OSIM_RL_INIT_POSE", "PARAMS_DIR", "PRESET_TRAIN_SIZES", "REFLEX_PARAM_COUNT",
    "RESIDUAL_SPACES", "RESUME_KEYS", "WARMUP_ACTIONS", "AgentConfig", "Config", "ESConfig", "PPOConfig",
    "TrainConfig", "default_run", "describe", "differences", "flatten", "from_dict", "load_config", "lookup",
    "make_config", "shipped_params_path", "to_dict", "upgrade_saved", "validate",
]  # fmt: skip


@dataclass(frozen=True)
class Config:
    env_name: str = "l2m2019"  # the env (envs.ALL_ENVS)
    env: Any = field(default_factory=lambda: envs.get_default_config("l2m2019"))  # the env's own config
    agent: AgentConfig = field(default_factory=AgentConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    es: ESConfig = field(default_factory=ESConfig)
    train: TrainConfig = field(default_factory=TrainConfig)


# Keys ``--resume`` accepts: run length, evaluation, checkpointing and logging. Everything else
# would change the trajectory the checkpoint belongs to.
RESUME_KEYS = (
    "train.total_env_steps", "train.eval_every_chunks", "train.eval_envs", "train.eval_max_steps",
    "train.watchdog_s", "train.time_budget_s", "train.checkpoint_every_chunks", "train.keep_checkpoints",
    "train.checkpoint_buffer", "train.keep_best", "train.rollback_drop",
    "train.rollback_step_factor", "train.tensorboard", "ppo.num_evals",
    "es.generations",
)  # fmt: skip


def make_config(overrides: dict[str, Any] | None = None, base: Config | None = None) -> Config:
    """``base`` (default ``Config()``) with dotted overrides applied, validated."""
    overrides = dict(overrides or {})
    config = base or Config()
    if isinstance(overrides.get("agent"), str):  # ``agent=ppo``: shorthand for agent.algorithm
        overrides["agent.algorithm"] = overrides.pop("agent")
    if "env_name" in overrides:
        name = overrides.pop("env_name")
        if name not in envs.ALL_ENVS:
            raise ValueError(f"config key 'env_name': unknown env {name!r}; available: {', '.join(envs.ALL_ENVS)}")
        if name != config.env_name:
            config = dataclasses.replace(config, env_name=name, env=envs.get_default_config(name))
    config = replace_fields(config, overrides)
    validate(config)
    return config


def load_config(path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> Config:
    """A YAML preset (nested sections ``env_name``, ``env``, ``agent``, ``train``; see ``configs/``)
    with dotted ``overrides`` on top, validated. No path: the defaults."""
    values = read_preset(path) if path is not None else {}
    return make_config({**values, **(overrides or {})})


def validate(config: Config) -> None:
    """Raise ValueError naming the first impossible value: each section checks its own keys
    (``AgentConfig.checks`` and the others), then the env its config."""
    for section in (config.agent, config.train, config.ppo, config.es):
        for key, ok, allowed in section.checks(config):
            if not ok:
                raise ValueError(f"config key {key!r} must be {allowed}, got {lookup(config, key)!r}")
    try:
        envs.validate_config(config.env_name, config.env)
    except (TypeError, ValueError) as error:
        raise type(error)(f"config key 'env': {error}") from None


def lookup(config: Config, key: str) -> Any:
    """The value at a dotted key."""
    value: Any = config
    for part in key.split("."):
        value = getattr(value, part)
    return value


def to_dict(config: Config) -> dict[str, Any]:
    """Nested plain values (tuples as lists), the form the run directory's config.yaml holds."""

    def plain(value):
        if dataclasses.is_dataclass(value):
            return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
        return list(value) if isinstance(value, tuple) else value

    return plain(config)


def from_dict(values: dict[str, Any]) -> Config:
    """Inverse of ``to_dict`` (validated, unknown keys refused; configs saved before the replay
    ratio existed are read as the runs they were, ``upgrade_saved``)."""
    return make_config(upgrade_saved(flatten(values)))


def upgrade_saved(flat: dict[str, Any]) -> dict[str, Any]:
    """A saved flat config in today's keys: ``train.updates_per_step`` u becomes
    ``train.replay_ratio`` u / num_envs, such a run had no observation normalisation and took its
    noise sizes in action units, and its ``agent.attention_stop_gradient`` (removed: the scores'
    gradient is always stopped) must be true. (Its env now has the bounded gait penalty.)"""
    if "train.updates_per_step" not in flat:
        return flat
    flat = dict(flat)
    per_step = flat.pop("train.updates_per_step")
    flat["train.replay_ratio"] = per_step / flat.get("train.num_envs", TrainConfig.num_envs)
    flat.setdefault("agent.normalize_observations", False)
    flat.setdefault("agent.noise_scale", "absolute")
    if flat.pop("agent.attention_stop_gradient", True) is not True:
        raise ValueError("config key 'agent.attention_stop_gradient': false is no longer supported")
    return flat


def differences(a: Config, b: Config) -> dict[str, tuple[Any, Any]]:
    """``{dotted key: (value in a, value in b)}`` for every field that differs."""
    fa, fb = flatten(to_dict(a)), flatten(to_dict(b))
    return {k: (fa.get(k), fb.get(k)) for k in sorted(set(fa) | set(fb)) if fa.get(k) != fb.get(k)}


def describe(config: Config | None = None) -> list[tuple[str, Any, str]]:
    """``(dotted key, value, meaning)`` for every field, from the dataclasses' own comments."""
    config = config or Config()
    rows: list[tuple[str, Any, str]] = []

    def walk(obj, prefix):
        docs = field_docs(type(obj))
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if dataclasses.is_dataclass(value):
                walk(value, f"{prefix}{f.name}.")
            else:
                rows.append((f"{prefix}{f.name}", value, docs.get(f.name, "")))

    walk(config, "")
    return rows

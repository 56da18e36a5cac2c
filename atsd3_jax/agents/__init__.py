"""The algorithms, each a package of the same shape: ``train.py`` (``train_run(config, run,
resume_step, stop)``: a run in a run directory), ``checkpoint.py`` (``load_policy(config,
checkpoints, step, seed)``: the policy of a checkpoint, rebuilt from the saved config without a
trainer) and their own networks and losses. ``AGENTS`` maps ``agent.algorithm`` to its package:
the SD3 family (DDPG, TD3, SD3 and their AE / attention variants) is one learner.

Shared by the algorithms: ``policy`` (the ``Policy`` a run gives), ``reflex`` (osim-rl's reflex
controller), ``residual`` (the reflex layers under a learned policy) and ``controller`` (a run's
whole controller on the bare env).
"""

from __future__ import annotations

import importlib
from types import ModuleType

AGENTS = {
    "ddpg": "atsd3_jax.agents.sd3",
    "td3": "atsd3_jax.agents.sd3",
    "sd3": "atsd3_jax.agents.sd3",
    "ppo": "atsd3_jax.agents.ppo",
    "cmaes": "atsd3_jax.agents.cmaes",
}


def _package(algorithm: str) -> str:
    if algorithm not in AGENTS:
        raise ValueError(f"agent.algorithm {algorithm!r}: one of {', '.join(AGENTS)}")
    return AGENTS[algorithm]


def trainer_of(algorithm: str) -> ModuleType:
    """The ``train`` module of ``agent.algorithm`` (its ``train_run``)."""
    return importlib.import_module(_package(algorithm) + ".train")


def checkpoints_of(algorithm: str) -> ModuleType:
    """The ``checkpoint`` module of ``agent.algorithm`` (its ``load_policy``)."""
    return importlib.import_module(_package(algorithm) + ".checkpoint")

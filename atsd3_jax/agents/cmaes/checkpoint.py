"""A CMA-ES run's policy: the best reflex parameters of a checkpoint as a stateful policy."""

from __future__ import annotations

import functools
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from atsd3_jax.agents import reflex
from atsd3_jax.agents.cmaes.es import make_controller
from atsd3_jax.agents.policy import Policy
from atsd3_jax.config import Config
from atsd3_jax.training.checkpoint import Checkpoints


@functools.cache
def _policy_functions(mode: str, fix_quirks: bool):
    controller = reflex.ReflexController(mode, fix_quirks)

    def init_carry(params, batch: int):
        return jax.vmap(controller.init)(jnp.broadcast_to(params, (batch, *params.shape)))

    def step(params, carry, obs):
        return jax.vmap(controller.step)(carry, obs)

    return init_carry, step


def reflex_policy(config: Config, params) -> Any:
    """A stateful ``run.Policy`` for reflex parameters (``policy.initial_carry(B)``, ``policy.step``)."""

    controller = make_controller(config)
    controller.check_params(params)
    init_carry, step = _policy_functions(controller.mode, controller.fix_quirks)
    return Policy(config, jnp.asarray(params, jnp.float32), None, init_carry=init_carry, step_fn=step)


POLICY_FILE = "params_best.txt"  # a shipped CMA-ES record's policy: the search's best, osim-rl's format


def load_shipped(config: Config, path, seed: int = 0) -> Policy:
    """The reflex policy of a shipped record's ``params_best.txt`` (written with every checkpoint:
    the same parameters as the last checkpoint's ``best_params``)."""
    return reflex_policy(config, reflex.load_params(path))


def load_policy(config: Config, checkpoints: Checkpoints, step: int, seed: int = 0) -> Policy:
    """The best reflex policy of checkpoint ``step`` (one search: ``seed`` is 0)."""
    meta = checkpoints.meta(step)
    return reflex_policy(config, np.asarray(meta["best_params"], np.float64))

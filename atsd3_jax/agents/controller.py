"""A run's whole controller on the bare env: what drives the leg from its observation to its action.

A run with ``agent.base_controller: reflex`` trains a residual: the env it acts in wraps the reflex
controller (``atsd3_jax.agents.residual``), and with ``agent.action_repeat`` k > 1 each action is held for
k control steps. ``whole_controller(policy)`` folds those layers into the policy: a stateful
``Policy`` (``initial_carry`` / ``step``) that maps the bare env's observation [B, 339] to its action
[B, 22] (excitations; with an exoskeleton, then its [0, 1] commands), carrying the reflex
controller's state, the held action and the step count (the attention pairs' index). Rolling the bare env with
it is rolling the run's own env with the residual policy (``tests/test_controller.py``: bit for
bit; with an action repeat, XLA fuses the held-action program differently and single
excitations differ by 1 ulp), so the controller can be deployed outside this project's env.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from atsd3_jax.agents.policy import Policy
from atsd3_jax.agents.residual import ReflexExoWrapper, ReflexResidualWrapper, bare_env, policy_env
from envs.wrappers import ActionRepeatWrapper

PAIRS_KEY = jax.random.PRNGKey(0)  # step i draws its attention pairs with fold_in(PAIRS_KEY, i)


@struct.dataclass
class ControllerCarry:
    """The whole controller's state for B envs."""

    reflex: Any  # the reflex controller's state per env (None without a base controller)
    held: jax.Array  # [B, A] the policy's last action (held for agent.action_repeat control steps)
    t: jax.Array  # control steps since the episode start


def layers(config) -> tuple[int, ReflexResidualWrapper | ReflexExoWrapper | None]:
    """(action repeat, the reflex layer or None) of the env a run's policy acts in."""
    env = policy_env(config)
    repeat = 1
    if isinstance(env, ActionRepeatWrapper):
        repeat, env = env.repeat, env.env
    return repeat, env if isinstance(env, ReflexResidualWrapper | ReflexExoWrapper) else None


def whole_controller(policy: Policy) -> Policy:
    """The run's whole controller on the bare env (``policy`` itself when it already is one). With
    attention, step i of the policy draws its pairs with ``fold_in(PRNGKey(0), i)``, as ``atsd3
    evaluate`` with seed 0 did in the run's env."""
    repeat, reflex_layer = layers(policy.config)
    if repeat == 1 and reflex_layer is None:
        return policy
    if policy.stateful:
        raise ValueError("a stateful policy under a reflex layer or an action repeat is not a configuration")
    action_size = policy_env(policy.config).action_size

    def act(params, t, obs):
        """The policy's own action for its step ``t`` (the wrapped env's step index)."""
        policy_params, pool = params
        pairs = None if policy.sampler is None else policy.sampler(pool, jax.random.fold_in(PAIRS_KEY, t), obs.shape[0])
        return policy.apply(policy_params, obs, pairs)

    def init_carry(params, batch: int) -> ControllerCarry:
        reflex = None
        if reflex_layer is not None:
            one = reflex_layer.reflex_init()
            reflex = jax.tree.map(lambda x: jnp.broadcast_to(x, (batch, *jnp.shape(x))), one)
        return ControllerCarry(reflex, jnp.zeros((batch, action_size), jnp.float32), jnp.zeros((), jnp.int32))

    def step_fn(params, carry: ControllerCarry, obs):
        def fresh():
            return act(params, carry.t // repeat, obs).astype(jnp.float32)

        action = fresh() if repeat == 1 else jax.lax.cond(carry.t % repeat == 0, fresh, lambda: carry.held)
        reflex, env_action = carry.reflex, action
        if reflex_layer is not None:
            reflex, env_action, _ = jax.vmap(reflex_layer.command)(carry.reflex, obs, action)
        return carry.replace(reflex=reflex, held=action, t=carry.t + 1), env_action

    return dataclasses.replace(policy, params=(policy.params, policy.pool), apply=None, pool=None, sampler=None,
                               init_carry=init_carry, step_fn=step_fn, bare_env=True)  # fmt: skip


def acting_env(policy: Policy):
    """The env ``policy`` acts in: the run's bare env for a whole controller, else the run's policy env."""
    return bare_env(policy.config) if policy.bare_env else policy_env(policy.config)

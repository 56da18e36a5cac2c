"""The env a policy acts in (``policy_env``), gait adjustment over a base controller (the learned
policy as a residual on osim-rl's reflex walker), and the reflex walker alongside the env for
prior data (``training_env``, ``train.warmup_actions: reflex``).

With ``agent.base_controller: reflex`` the policy does not send excitations itself: its actions are
corrections in [-``agent.residual_scale``, +``agent.residual_scale``], added to the reflex
controller's excitations (``atsd3_jax.agents.reflex``, parameters ``agent.base_params``) and clipped to
[0, 1]; with ``agent.residual_space: reflex_params`` they are offsets to the reflex parameters at
each step instead (``ReflexModulationWrapper``). The reflex controller's own state (phases, contact
memory) lives in the env state's ``info["reflex"]``, is reset with the episode and moves with every
step, so training, evaluation, rendering and the report all see one env: ``policy_env(config)``. A
zero residual is the reflex gait itself, the "unadjusted" gait of the paper's Table 3; what the
policy learns is the adjustment towards the normative curves (Table 4).

With an exoskeleton on the env (``env.exo``) and ``agent.base_controller: reflex``, the reflex
controller drives the (patient's) muscles alone and the policy commands the exoskeleton only
(``ReflexExoWrapper``): the human-in-the-loop set-up of learned assistance. With
``agent.exo_human_residual`` the policy also corrects the reflex excitations (a residual, as
without an exoskeleton): the human adapts to the device while the device's controller learns, as
Luo et al. 2024 train the human's and the exoskeleton's controllers together.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

import envs
from envs.l2m2019 import N_MUSCLES
from envs.mjx_env import MjxEnv, State
from envs.patient_config import exo_enabled
from envs.wrappers import ActionRepeatWrapper, Wrapper


class ReflexLayer(Wrapper):
    """An env with osim-rl's reflex controller (``controller`` at ``params``) running beside it."""

    def __init__(self, env: MjxEnv, controller, params):
        super().__init__(env)
        controller.check_params(params)
        self.controller = controller
        self.params = np.asarray(params, np.float32)

    def reflex_init(self):
        """The reflex controller's state at an episode start."""
        return self.controller.init(self.params)


class ReflexResidualWrapper(ReflexLayer):
    """One env whose actions are corrections to the reflex controller's excitations."""

    def __init__(self, env: MjxEnv, controller, params, scale: float):
        super().__init__(env, controller, params)
        self.scale = float(scale)
        self.action_low, self.action_high = -self.scale, self.scale

    def command(self, reflex_state, obs: jax.Array, action: jax.Array):
        """What the env receives for the policy's ``action`` at ``obs``: (the reflex controller's
        next state, the env's action, the correction applied). Pure: ``step`` and the run's whole
        controller (``atsd3_jax.agents.controller``) both act through it."""
        reflex_state, base = self.controller.step(reflex_state, obs)
        residual = jnp.clip(action, self.action_low, self.action_high)
        return reflex_state, jnp.clip(base + residual, 0.0, 1.0), residual

    def reset(self, rng: jax.Array) -> State:
        state = self.env.reset(rng)
        metrics = {**state.metrics, "residual/abs_mean": jnp.zeros(())}
        return state.replace(info={**state.info, "reflex": self.reflex_init()}, metrics=metrics)

    def step(self, state: State, action: jax.Array) -> State:
        reflex_state, env_action, residual = self.command(state.info["reflex"], state.obs, action)
        nxt = self.env.step(state, env_action)
        metrics = {**nxt.metrics, "residual/abs_mean": jnp.mean(jnp.abs(residual))}
        return nxt.replace(info={**nxt.info, "reflex": reflex_state}, metrics=metrics)


class ReflexModulationWrapper(ReflexResidualWrapper):
    """One env whose actions, in [-scale, scale] per reflex parameter, are offsets to the reflex
    controller's parameters for that step (``agent.residual_space: reflex_params``): the policy
    modulates the spinal reflexes' gains, offsets and targets (as Song & Geyer 2015's supraspinal
    layer does) instead of adding to their excitations, so every correction still passes through
    the reflex loops. The reflex state keeps its base parameters between steps; construction, reset
    and step are ``ReflexResidualWrapper``'s (only ``command`` differs). The parameters named in
    ``wide`` (``agent.residual_wide_params``) take offsets up to ``wide_scale`` instead: the clipped
    action on them is multiplied by ``wide_scale / scale``."""

    def __init__(self, env: MjxEnv, controller, params, scale: float, wide: tuple = (), wide_scale: float = 0.5):
        super().__init__(env, controller, params, scale)
        from atsd3_jax.agents.reflex import PARAMS_INDEX

        gain = np.ones(self.params.size, np.float32)  # one set of parameters, or one per leg
        n = controller.num_params
        gain[[PARAMS_INDEX[name] + leg * n for name in wide for leg in range(self.params.size // n)]] = (
            float(wide_scale) / self.scale
        )
        self.offset_gain = gain

    @property
    def action_size(self) -> int:
        return self.params.size

    def command(self, reflex_state, obs: jax.Array, action: jax.Array):
        offset = jnp.clip(action, self.action_low, self.action_high) * self.offset_gain
        modulated = reflex_state.replace(control=self.controller.control_values(self.params + offset))
        nxt_state, excitation = self.controller.step(modulated, obs)
        return nxt_state.replace(control=reflex_state.control), excitation, offset


class ReflexExoWrapper(ReflexLayer):
    """One env where the reflex controller sends the 22 excitations and the policy's actions, in
    [-scale, scale], are the exoskeleton's torque commands (x each torque's peak).

    With ``residual_scale`` > 0 the human adapts too: the actions, in [-1, 1], are 22 corrections
    to the reflex excitations (x ``residual_scale``, the sums clipped to [0, 1]) and then the exo
    commands (x ``scale``)."""

    def __init__(self, env: MjxEnv, controller, params, scale: float = 1.0, residual_scale: float = 0.0):
        super().__init__(env, controller, params)
        self.scale, self.residual_scale = float(scale), float(residual_scale)
        bound = 1.0 if self.residual_scale > 0 else self.scale
        self.action_low, self.action_high = -bound, bound

    @property
    def action_size(self) -> int:
        return self.env.exo_size + (N_MUSCLES if self.residual_scale > 0 else 0)

    def command(self, reflex_state, obs: jax.Array, action: jax.Array):
        """(the reflex controller's next state, the env's action: excitations then [0, 1] exo
        commands, the excitation corrections: zeros unless the human adapts); see
        ``ReflexResidualWrapper.command``."""
        reflex_state, excitation = self.controller.step(reflex_state, obs)
        action = jnp.clip(action, self.action_low, self.action_high)
        exo = action[-self.env.exo_size :]
        residual = jnp.zeros_like(excitation)
        if self.residual_scale > 0:
            residual = self.residual_scale * action[: -self.env.exo_size]
            excitation = jnp.clip(excitation + residual, 0.0, 1.0)
            exo = self.scale * exo
        command = (exo + 1.0) / 2.0  # the env's [0, 1] commands
        return reflex_state, jnp.concatenate([excitation, command]), residual

    def reset(self, rng: jax.Array) -> State:
        state = self.env.reset(rng)
        if self.residual_scale > 0:
            state = state.replace(metrics={**state.metrics, "residual/abs_mean": jnp.zeros(())})
        return state.replace(info={**state.info, "reflex": self.reflex_init()})

    def step(self, state: State, action: jax.Array) -> State:
        reflex_state, env_action, residual = self.command(state.info["reflex"], state.obs, action)
        nxt = self.env.step(state, env_action)
        if self.residual_scale > 0:
            nxt = nxt.replace(metrics={**nxt.metrics, "residual/abs_mean": jnp.mean(jnp.abs(residual))})
        return nxt.replace(info={**nxt.info, "reflex": reflex_state})


class ReflexPriorWrapper(ReflexLayer):
    """The env unchanged (actions are excitations), with the reflex walker run alongside: at reset
    and after every step ``info["reflex_action"]`` holds the reflex controller's excitations for
    the state's observation (its own state in ``info["reflex"]``, moved by every step whatever the
    action was). The trainer acts with them during the warm-up (``train.warmup_actions: reflex``):
    the reflex walker's transitions as prior data in the replay buffer."""

    def _with_reflex(self, state: State, reflex_state) -> State:
        reflex_state, action = self.controller.step(reflex_state, state.obs)
        return state.replace(info={**state.info, "reflex": reflex_state, "reflex_action": action})

    def reset(self, rng: jax.Array) -> State:
        return self._with_reflex(self.env.reset(rng), self.reflex_init())

    def step(self, state: State, action: jax.Array) -> State:
        return self._with_reflex(self.env.step(state, action), state.info["reflex"])


def reflex_controller(agent):
    """The reflex controller and parameters of ``agent.base_*``."""
    return _reflex(agent.base_params, agent.base_mode, agent.base_fix_quirks)


def _reflex(params: str, mode: str, fix_quirks: bool):
    from atsd3_jax.agents.reflex import ReflexController, load_params

    return ReflexController(mode, fix_quirks), load_params(params)


def training_env(config) -> MjxEnv:
    """The env the trainer steps: ``policy_env``, with the reflex walker alongside it for
    ``train.warmup_actions: reflex`` (``ReflexPriorWrapper``)."""
    env = policy_env(config)
    if config.train.warmup_actions != "reflex":
        return env
    return ReflexPriorWrapper(env, *reflex_controller(config.agent))


def policy_env(config) -> MjxEnv:
    """The env a run's policy acts in: the run's env; with ``agent.base_controller: reflex`` under
    the reflex controller (which acts at every control step); with ``agent.action_repeat`` k > 1
    each of the policy's actions held for k control steps. Built once per setting in a process."""
    a = config.agent
    base = (a.base_controller, a.base_params, a.base_mode, a.base_fix_quirks, a.residual_scale, a.exo_command_scale,
            a.exo_human_residual, a.residual_space, tuple(a.residual_wide_params), a.residual_wide_scale)  # fmt: skip
    return _policy_env(config.env_name, config.env, base if a.base_controller != "none" else None, a.action_repeat)


def bare_env(config) -> MjxEnv:
    """The run's env itself, without the reflex layer or the action repeat (built once per env config)."""
    return _policy_env(config.env_name, config.env, None, 1)


@functools.cache
def _policy_env(env_name: str, env_config, base, action_repeat: int) -> MjxEnv:
    env = envs.load(env_name, config=env_config)
    if base is not None:
        _, params, mode, fix_quirks, scale, exo_scale, human_residual, space, wide, wide_scale = base
        if exo_enabled(env_config):
            env = ReflexExoWrapper(env, *_reflex(params, mode, fix_quirks), exo_scale, scale if human_residual else 0.0)
        elif space == "reflex_params":
            env = ReflexModulationWrapper(env, *_reflex(params, mode, fix_quirks), scale, wide, wide_scale)
        else:
            env = ReflexResidualWrapper(env, *_reflex(params, mode, fix_quirks), scale)
    return ActionRepeatWrapper(env, action_repeat) if action_repeat > 1 else env

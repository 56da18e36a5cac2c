"""A PPO run's policy: the deterministic policy of a checkpoint's normaliser and policy parameters."""

from __future__ import annotations

import jax
from brax.training.agents.ppo import networks as ppo_networks

from atsd3_jax.agents.policy import Policy
from atsd3_jax.agents.ppo.networks import abstract_params, make_networks, to_env_action
from atsd3_jax.agents.residual import policy_env
from atsd3_jax.config import Config
from atsd3_jax.training.checkpoint import Checkpoints


def load_policy(config: Config, checkpoints: Checkpoints, step: int, seed: int = 0) -> Policy:
    """The deterministic PPO policy of checkpoint ``step`` (one seed: ``seed`` is 0)."""

    base_env = policy_env(config)
    obs_size, action_size = base_env.observation_size, base_env.action_size
    params = checkpoints.restore(step, {"ppo_params": abstract_params(config, obs_size, action_size)})["ppo_params"]
    networks = make_networks(config, obs_size, action_size)
    make_policy = ppo_networks.make_inference_fn(networks)
    low, high = float(base_env.action_low), float(base_env.action_high)

    @jax.jit
    def apply(params, obs, pairs=None):
        action, _ = make_policy(params, deterministic=True)(obs, jax.random.PRNGKey(0))
        return to_env_action(action, low, high)

    return Policy(config, params, apply)

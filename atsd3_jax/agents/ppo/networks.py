"""PPO's networks: brax's PPO policy and value MLPs for the config's sizes, and brax's [-1, 1]
actions onto the env's bounds."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from brax.training.acme import running_statistics, specs
from brax.training.agents.ppo import networks as ppo_networks

from atsd3_jax.config import Config
from atsd3_jax.training.checkpoint import abstract_like


def to_env_action(action: jax.Array, low: float, high: float) -> jax.Array:
    """brax's [-1, 1] actions onto the env's bounds."""
    return low + (jnp.clip(action, -1.0, 1.0) + 1.0) * 0.5 * (high - low)


def network_factory(config: Config):
    p = config.ppo
    return functools.partial(
        ppo_networks.make_ppo_networks,
        policy_hidden_layer_sizes=tuple(p.policy_hidden),
        value_hidden_layer_sizes=tuple(p.value_hidden),
    )


def make_networks(config: Config, obs_size: int, action_size: int):
    normalize = running_statistics.normalize if config.ppo.normalize_observations else (lambda x, y: x)
    return network_factory(config)(obs_size, action_size, preprocess_observations_fn=normalize)


def abstract_params(config: Config, obs_size: int, action_size: int):
    networks = make_networks(config, obs_size, action_size)

    def init():
        key = jax.random.PRNGKey(0)
        normalizer = running_statistics.init_state(specs.Array((obs_size,), jnp.dtype("float32")))
        return normalizer, networks.policy_network.init(key), networks.value_network.init(key)

    abstract = jax.eval_shape(init)
    rep = jax.sharding.SingleDeviceSharding(jax.devices()[0])
    return abstract_like(abstract, jax.tree.map(lambda _: rep, abstract))

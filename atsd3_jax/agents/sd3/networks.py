"""Flax networks of the SD3 family: actor and critic MLPs, stacked into ensembles.

Table 2 of Li et al. 2023: hidden 256-128-64 for both. The actor's tanh head is mapped affinely to
the action bounds (the env's [0, 1] excitations); layer norm in the actor is an option (Plappert
et al.'s parameter-space noise wants it). The critic is an MLP on concat(obs, action) whose first
layer is split exactly into an observation part and an action part, so a target that scores K
actions of one next state computes the observation part once (``Critic.embed`` then
``Critic.head``). Ensembles (two actors and two critics in SD3) are parameters stacked on a
leading member axis and evaluated with ``jax.vmap`` (``init_stacked`` / ``SD3Networks``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import flax.linen as nn
import jax
import jax.numpy as jnp

Params = dict


class MLP(nn.Module):
    hidden: Sequence[int]
    out: int
    layer_norm: bool = False
    zero_output: bool = False  # the output layer starts at 0 (a residual policy starts as its base)

    @nn.compact
    def __call__(self, x):
        for width in self.hidden:
            x = nn.Dense(width)(x)
            if self.layer_norm:
                x = nn.LayerNorm()(x)
            x = nn.relu(x)
        if self.zero_output:
            return nn.Dense(self.out, kernel_init=nn.initializers.zeros_init())(x)
        return nn.Dense(self.out)(x)


class Actor(nn.Module):
    """Deterministic policy: tanh head mapped to [low, high]."""

    action_size: int
    hidden: Sequence[int] = (256, 128, 64)
    low: float = 0.0
    high: float = 1.0
    layer_norm: bool = False
    zero_output: bool = False  # starts at the middle of the bounds (0 for a residual's symmetric ones)

    @nn.compact
    def __call__(self, obs):
        u = jnp.tanh(MLP(self.hidden, self.action_size, self.layer_norm, self.zero_output)(obs))
        return self.low + 0.5 * (u + 1.0) * (self.high - self.low)


class Critic(nn.Module):
    """Q(s, a): an MLP on concat(obs, action), its first layer split into obs and action parts.

    ``__call__(obs, action)`` equals ``head(embed(obs), action)``; ``embed`` may be computed once
    and broadcast against many actions (``embedding[..., None, :]`` with actions ``[..., K, A]``).
    """

    obs_size: int
    action_size: int
    hidden: Sequence[int] = (256, 128, 64)
    layer_norm: bool = False  # LayerNorm after every hidden layer (the first one included)

    def setup(self):
        fan_in = self.obs_size + self.action_size
        self.input_kernel = self.param("input_kernel", nn.initializers.lecun_normal(), (fan_in, self.hidden[0]))
        self.input_bias = self.param("input_bias", nn.initializers.zeros_init(), (self.hidden[0],))
        self.input_norm = nn.LayerNorm() if self.layer_norm else None
        self.trunk = MLP(tuple(self.hidden[1:]), 1, self.layer_norm)

    def embed(self, obs):
        """The observation's share of the first layer (pre-activation, bias included)."""
        return obs @ self.input_kernel[: self.obs_size] + self.input_bias

    def head(self, embedding, action):
        x = embedding + action @ self.input_kernel[self.obs_size :]
        if self.input_norm is not None:
            x = self.input_norm(x)
        return self.trunk(nn.relu(x))[..., 0]

    def __call__(self, obs, action):
        return self.head(self.embed(obs), action)


class Autoencoder(nn.Module):
    """Encoder MLP to a small latent and decoder MLP back out (Table 2: 256-128-64-32-16 -> 3 -> 16-32-64)."""

    out_size: int  # the observation size (reconstruction) or the paper code's feature width
    encoder_hidden: Sequence[int] = (256, 128, 64, 32, 16)
    latent_size: int = 3
    decoder_hidden: Sequence[int] = (16, 32, 64)
    latent_tanh: bool = False  # the latent through tanh (bounded, as SAC-AE's)

    def setup(self):
        self.encoder = MLP(tuple(self.encoder_hidden), self.latent_size)
        self.decoder = MLP(tuple(self.decoder_hidden), self.out_size)

    def encode(self, obs):
        latent = self.encoder(obs)
        return jnp.tanh(latent) if self.latent_tanh else latent

    def decode(self, latent):
        return self.decoder(latent)

    def __call__(self, obs):
        return self.decode(self.encode(obs))


def init_stacked(module: nn.Module, key: jax.Array, size: int, *example) -> Params:
    """Parameters of ``size`` independently initialised members, stacked on a leading axis."""
    return jax.vmap(lambda k: module.init(k, *example))(jax.random.split(key, size))


@dataclass(frozen=True)
class SD3Networks:
    """The actor and critic modules and their ensemble calls (params stacked on axis 0)."""

    actor: Actor
    critic: Critic
    num_actors: int
    num_critics: int

    def init(self, key: jax.Array) -> tuple[Params, Params]:
        ka, kc = jax.random.split(key)
        obs = jnp.zeros((1, self.critic.obs_size))
        act = jnp.zeros((1, self.actor.action_size))
        return init_stacked(self.actor, ka, self.num_actors, obs), init_stacked(
            self.critic, kc, self.num_critics, obs, act
        )

    def actors(self, actor_params: Params, obs: jax.Array) -> jax.Array:
        """Every actor on the same obs: [members, ..., action]."""
        return jax.vmap(self.actor.apply, in_axes=(0, None))(actor_params, obs)

    def critics(self, critic_params: Params, obs: jax.Array, action: jax.Array) -> jax.Array:
        """Every critic on the same (obs, action): [members, ...]."""
        return jax.vmap(self.critic.apply, in_axes=(0, None, None))(critic_params, obs, action)

    def critics_paired(self, critic_params: Params, obs: jax.Array, actions: jax.Array) -> jax.Array:
        """Critic i on (obs, actions[i]): [members, ...]."""
        return jax.vmap(self.critic.apply, in_axes=(0, None, 0))(critic_params, obs, actions)

    def critics_many_actions(self, critic_params: Params, obs: jax.Array, actions: jax.Array) -> jax.Array:
        """Every critic on obs [B, O] against K actions per obs [B, K, A]: [members, B, K].

        The first layer's observation part is computed once per obs, not K times.
        """

        def one(params):
            embedding = self.critic.apply(params, obs, method=Critic.embed)
            return self.critic.apply(params, embedding[..., None, :], actions, method=Critic.head)

        # members one after the other (a loop, not vmap or independent ops): on CPU, XLA would
        # otherwise run the members' large matmuls concurrently, fighting over the same cores
        return jax.lax.map(one, critic_params)


def make_networks(obs_size: int, action_size: int, agent, action_low: float, action_high: float) -> SD3Networks:
    """The networks an ``AgentConfig`` asks for."""
    zero = agent.base_controller != "none" and agent.residual_zero_init
    actor = Actor(action_size, tuple(agent.actor_hidden), action_low, action_high, agent.actor_layer_norm, zero)
    critic = Critic(obs_size, action_size, tuple(agent.critic_hidden), agent.critic_layer_norm)
    return SD3Networks(actor, critic, agent.num_actors, agent.num_critics)


def member(params: Params, index) -> Params:
    """Members ``index`` (an int or a slice) of stacked parameters."""
    return jax.tree.map(lambda x: x[index], params)


def take(params: Params, start, count: int) -> Params:
    """Members ``start .. start + count - 1`` (``start`` may be traced), keeping the member axis."""
    return jax.tree.map(lambda x: jax.lax.dynamic_slice_in_dim(x, start, count, 0), params)


def put(params: Params, start, value: Params) -> Params:
    """``params`` with members from ``start`` replaced by ``value`` (stacked)."""
    return jax.tree.map(lambda x, v: jax.lax.dynamic_update_slice_in_dim(x, v.astype(x.dtype), start, 0), params, value)


def stack1(params: Params) -> Params:
    """One member's parameters with a leading member axis of size 1."""
    return jax.tree.map(lambda x: x[None], params)

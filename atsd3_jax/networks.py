"""Flax networks of the SD3 family: actor and critic MLPs and their ensembles.

Table 2 of Li et al. 2023: hidden 256-128-64 for both. The actor's tanh head is mapped affinely to
the action bounds (the env's [0, 1] excitations); layer norm in the actor is an option (Plappert
et al.'s parameter-space noise wants it). Ensembles (two actors, two critics in SD3; one in DDPG)
are one module vmapped over a leading member axis of the parameters (``nn.vmap``), so a single
call evaluates every member.
"""

from __future__ import annotations

from collections.abc import Sequence

import flax.linen as nn
import jax.numpy as jnp


class MLP(nn.Module):
    hidden: Sequence[int]
    out: int
    layer_norm: bool = False

    @nn.compact
    def __call__(self, x):
        for width in self.hidden:
            x = nn.Dense(width)(x)
            if self.layer_norm:
                x = nn.LayerNorm()(x)
            x = nn.relu(x)
        return nn.Dense(self.out)(x)


class Actor(nn.Module):
    """Deterministic policy: tanh head mapped to [low, high]."""

    action_size: int
    hidden: Sequence[int] = (256, 128, 64)
    low: float = 0.0
    high: float = 1.0
    layer_norm: bool = False

    @nn.compact
    def __call__(self, obs):
        u = jnp.tanh(MLP(self.hidden, self.action_size, self.layer_norm)(obs))
        return self.low + 0.5 * (u + 1.0) * (self.high - self.low)


class Critic(nn.Module):
    """Q(s, a): the MLP on the concatenated observation and action."""

    hidden: Sequence[int] = (256, 128, 64)

    @nn.compact
    def __call__(self, obs, action):
        return MLP(self.hidden, 1)(jnp.concatenate([obs, action], axis=-1))[..., 0]


def ensemble(module: type[nn.Module], size: int, in_axes=None) -> type[nn.Module]:
    """``module`` with ``size`` independent members; inputs shared (``in_axes=None``) or split."""
    return nn.vmap(
        module,
        variable_axes={"params": 0},
        split_rngs={"params": True},
        in_axes=in_axes,
        out_axes=0,
        axis_size=size,
    )

"""The SD3-family training step: one learner for DDPG, TD3 and SD3.

The learner trains "groups": SD3 has two (actor i with critic i, each with its own batch, one
after the other, as in Pan et al.'s code); TD3 one (the actor with both critics, clipped double Q,
delayed actor and target updates); DDPG one (one actor, one critic). Parameters of the actors and
critics are stacked on a member axis, each member with its own Adam state, so a group updates
exactly its own members. Acting picks, per state, the actor whose own critic scores its action
higher (SD3); with one actor, that actor.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax
from flax import struct

from atsd3_jax import losses, replay_buffer
from atsd3_jax.networks import Params, SD3Networks, member, set_member


@struct.dataclass
class LearnerState:
    actor_params: Params  # stacked [num_actors, ...]
    critic_params: Params  # stacked [num_critics, ...]
    target_actor_params: Params
    target_critic_params: Params
    actor_opt_state: optax.OptState  # per member, stacked
    critic_opt_state: optax.OptState
    num_updates: jax.Array  # int32


class Group(NamedTuple):
    actor: int  # the actor this group trains
    critics: slice  # the critics it trains (and soft-updates)
    actor_critic: int  # the critic the actor maximises


def soft_update(target: Params, online: Params, tau: float) -> Params:
    return jax.tree.map(lambda t, o: t + tau * (o - t), target, online)


class Learner:
    """Static parts (networks, optimisers, hyperparameters); all state is in ``LearnerState``."""

    def __init__(self, networks: SD3Networks, agent, mesh: jax.sharding.Mesh | None = None):
        """``mesh``: a 1-D device mesh (axis ``"data"``) to shard each minibatch over (data-parallel)."""
        self.networks = networks
        self.agent = agent
        self.mesh = mesh
        self.actor_optimizer = optax.adam(agent.actor_learning_rate)
        self.critic_optimizer = optax.adam(agent.critic_learning_rate)
        if networks.num_actors == networks.num_critics:
            self.groups = tuple(Group(i, slice(i, i + 1), i) for i in range(networks.num_actors))
        else:
            self.groups = (Group(0, slice(0, networks.num_critics), 0),)

    def init(self, key: jax.Array) -> LearnerState:
        actor_params, critic_params = self.networks.init(key)
        return LearnerState(
            actor_params,
            critic_params,
            actor_params,
            critic_params,
            jax.vmap(self.actor_optimizer.init)(actor_params),
            jax.vmap(self.critic_optimizer.init)(critic_params),
            jnp.zeros((), jnp.int32),
        )

    def update(self, state: LearnerState, buffer: replay_buffer.ReplayBufferState, key: jax.Array):
        """One update: every group, each on its own minibatch sampled from ``buffer``."""
        agent, nets = self.agent, self.networks
        update_actor = state.num_updates % agent.actor_delay == 0
        logs = []
        for group in self.groups:
            key, batch_key, noise_key = jax.random.split(key, 3)
            batch = replay_buffer.sample(buffer, batch_key, agent.batch_size)
            batch = self._shard_batch(batch)
            targets = losses.target_values(
                member(state.target_actor_params, group.actor),
                state.target_critic_params,
                batch,
                noise_key,
                nets,
                agent,
            )
            critics = member(state.critic_params, group.critics)
            critic_opt = member(state.critic_opt_state, group.critics)
            (c_loss, q_mean), grads = jax.value_and_grad(losses.critic_loss, has_aux=True)(
                critics, batch, targets, nets
            )
            updates, critic_opt = jax.vmap(self.critic_optimizer.update)(grads, critic_opt, critics)
            critics = optax.apply_updates(critics, updates)
            state = state.replace(
                critic_params=set_member(state.critic_params, group.critics, critics),
                critic_opt_state=set_member(state.critic_opt_state, group.critics, critic_opt),
            )

            actor = member(state.actor_params, group.actor)
            actor_opt = member(state.actor_opt_state, group.actor)
            scoring_critic = member(state.critic_params, group.actor_critic)
            a_loss, a_grads = jax.value_and_grad(losses.actor_loss)(actor, scoring_critic, batch.obs, nets)
            a_updates, new_actor_opt = self.actor_optimizer.update(a_grads, actor_opt, actor)
            new_actor = optax.apply_updates(actor, a_updates)
            new_target_actor = soft_update(member(state.target_actor_params, group.actor), new_actor, agent.tau)
            new_target_critics = soft_update(member(state.target_critic_params, group.critics), critics, agent.tau)
            if agent.actor_delay > 1:  # TD3: actor and targets move every actor_delay updates only
                keep = jax.tree.map
                new_actor, new_actor_opt = keep(
                    lambda n, o: jnp.where(update_actor, n, o), (new_actor, new_actor_opt), (actor, actor_opt)
                )
                new_target_actor = keep(
                    lambda n, o: jnp.where(update_actor, n, o),
                    new_target_actor,
                    member(state.target_actor_params, group.actor),
                )
                new_target_critics = keep(
                    lambda n, o: jnp.where(update_actor, n, o),
                    new_target_critics,
                    member(state.target_critic_params, group.critics),
                )
            state = state.replace(
                actor_params=set_member(state.actor_params, group.actor, new_actor),
                actor_opt_state=set_member(state.actor_opt_state, group.actor, new_actor_opt),
                target_actor_params=set_member(state.target_actor_params, group.actor, new_target_actor),
                target_critic_params=set_member(state.target_critic_params, group.critics, new_target_critics),
            )
            logs.append(
                {"critic_loss": c_loss, "actor_loss": a_loss, "q_mean": q_mean, "target_mean": jnp.mean(targets)}
            )
        metrics = {f"learner/{k}": jnp.mean(jnp.stack([log[k] for log in logs])) for k in logs[0]}
        return state.replace(num_updates=state.num_updates + 1), metrics

    def _shard_batch(self, batch: replay_buffer.Transition) -> replay_buffer.Transition:
        if self.mesh is None or self.mesh.size == 1:
            return batch
        spec = jax.sharding.NamedSharding(self.mesh, jax.sharding.PartitionSpec("data"))
        return jax.lax.with_sharding_constraint(batch, spec)

    def policy(self, state: LearnerState, obs: jax.Array) -> jax.Array:
        """Deterministic action for obs [..., O]: the best actor by its own critic (SD3)."""
        actions = self.networks.actors(state.actor_params, obs)  # [members, ..., A]
        if self.networks.num_actors == 1:
            return actions[0]
        scores = self.networks.critics_paired(
            member(state.critic_params, slice(0, self.networks.num_actors)), obs, actions
        )
        best = jnp.argmax(scores, axis=0)  # [...]
        return jnp.take_along_axis(actions, best[None, ..., None], axis=0)[0]

    def explore(self, state: LearnerState, obs: jax.Array, key: jax.Array) -> jax.Array:
        """The policy's action plus Gaussian exploration noise, clipped to the bounds."""
        action = self.policy(state, obs)
        noisy = action + self.agent.exploration_noise * jax.random.normal(key, action.shape)
        return jnp.clip(noisy, self.networks.actor.low, self.networks.actor.high)

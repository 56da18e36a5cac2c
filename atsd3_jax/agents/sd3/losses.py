"""Losses of the SD3 family as pure functions, parameters first.

One target serves all three algorithms (``AgentConfig`` decides the sizes): K noisy next actions
from a target actor, each scored by the minimum over the target critics, reduced by the softmax
operator. SD3: K = 50, two target critics; TD3: K = 1 (target smoothing), two critics (clipped
double Q); DDPG: K = 1, no noise, one critic (softmax of one value is that value).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from atsd3_jax.agents.sd3.networks import Params, SD3Networks
from atsd3_jax.agents.sd3.replay_buffer import Transition
from atsd3_jax.agents.sd3.softmax import softmax_operator


def noise_log_density(noise: jax.Array, std: float) -> jax.Array:
    """log N(noise; 0, std^2 I) summed over the action axis."""
    return jnp.sum(-0.5 * (noise / std) ** 2 - jnp.log(std) - 0.5 * jnp.log(2 * jnp.pi), axis=-1)


def target_values(
    target_actor_params: Params,
    target_critic_params: Params,
    batch: Transition,
    key: jax.Array,
    networks: SD3Networks,
    agent,
    next_actor_obs: jax.Array | None = None,
) -> jax.Array:
    """y = r + gamma * discount * softmax_beta(min_j Q'_j(s', a_k)), a_k = clip(pi'(s') + clip(eps_k)).

    ``target_actor_params``: one actor; ``target_critic_params``: all critics (stacked). All K
    samples of all B next states are one batch; the critics' first layer on s' is computed once.
    ``batch.discount`` is 0 only at termination, so truncated episodes bootstrap. ``next_actor_obs``:
    what the actor sees of s' where it differs from the critics' ``batch.next_obs``. Returns [B].
    """
    actor_obs = batch.next_obs if next_actor_obs is None else next_actor_obs
    next_action = networks.actor.apply(target_actor_params, actor_obs)  # [B, A]
    b, a = next_action.shape
    unit = agent.noise_unit(networks.actor.low, networks.actor.high)
    k, std, clip = agent.target_samples, agent.target_noise * unit, agent.noise_clip * unit
    raw_noise = std * jax.random.normal(key, (b, k, a))
    noise = jnp.clip(raw_noise, -clip, clip)
    actions = jnp.clip(next_action[:, None, :] + noise, networks.actor.low, networks.actor.high)  # [B, K, A]
    q = jnp.min(networks.critics_many_actions(target_critic_params, batch.next_obs, actions), axis=0)  # [B, K]
    # the density of the noise as drawn, before the clip: SD3's code (calc_pdf, then clamp)
    log_p = noise_log_density(raw_noise, std) if agent.importance_sampling and std > 0 else None
    value = softmax_operator(q, agent.softmax_beta, log_p)
    return jax.lax.stop_gradient(batch.reward + agent.gamma * batch.discount * value)


def critic_loss(critic_params: Params, batch: Transition, targets: jax.Array, networks: SD3Networks):
    """Sum over the given (stacked) critics of the mean squared TD error; aux: mean Q."""
    q = networks.critics(critic_params, batch.obs, batch.action)  # [members, B]
    return jnp.sum(jnp.mean((q - targets) ** 2, axis=-1)), jnp.mean(q)


def actor_loss(
    actor_params: Params,
    critic_params: Params,
    obs: jax.Array,
    networks: SD3Networks,
    action_penalty: float = 0.0,
    action_scale: float = 1.0,
    anchor: jax.Array | float = 0.0,
    clone_only: jax.Array | bool = False,
    critic_obs: jax.Array | None = None,
) -> jax.Array:
    """-mean Q(s, pi(s)) for one actor and one critic (gradients reach the actor only; ``critic_obs``:
    what the critic sees of s where it differs from the actor's ``obs``).

    With ``action_penalty`` w > 0 (TD3+BC's form): -mean Q / mean |Q| + w D, the Q scale held fixed,
    where D = mean(((pi(s) - anchor) / action_scale)^2) pulls the actor towards ``anchor``: 0 for a
    residual policy (its base controller's gait), the minibatch's actions for behaviour cloning.
    ``clone_only`` (traced): D alone, a behaviour-cloning warm start."""
    action = networks.actor.apply(actor_params, obs)
    q_obs = obs if critic_obs is None else critic_obs
    q = networks.critic.apply(jax.lax.stop_gradient(critic_params), q_obs, action)
    deviation = jnp.mean(((action - anchor) / action_scale) ** 2)
    if action_penalty == 0:
        loss = -jnp.mean(q)
    else:
        q_scale = jax.lax.stop_gradient(jnp.maximum(jnp.mean(jnp.abs(q)), 1e-6))
        loss = -jnp.mean(q) / q_scale + action_penalty * deviation
    if clone_only is False:  # no cloning phase: the plain objective (and no deviation to compute)
        return loss
    return jnp.where(clone_only, deviation, loss)

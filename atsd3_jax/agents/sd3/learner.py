"""The SD3-family training step: one learner for DDPG, TD3 and SD3.

The learner trains "groups": SD3 has two (actor i with critic i, each with its own batch, one
after the other, as in Pan et al.'s code); TD3 one (the actor with both critics, clipped double Q,
delayed actor and target updates); DDPG one (one actor, one critic). Parameters of the actors and
critics are stacked on a member axis, each member with its own Adam state, so a group updates
exactly its own members. Acting picks, per state, the actor whose own critic scores its action
higher (SD3); with one actor, that actor. Actor and critic see the representation's features of
the observations (``atsd3_jax.agents.sd3.representation``), normalised by running statistics that the
training loop updates (``update_stats``) and the learner state carries.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import optax
from flax import struct

from atsd3_jax.agents.sd3 import losses, param_noise, replay_buffer
from atsd3_jax.agents.sd3.networks import Params, SD3Networks, make_networks, member, put, stack1, take
from atsd3_jax.agents.sd3.representation import Representation


@struct.dataclass
class LearnerState:
    actor_params: Params  # stacked [num_actors, ...]
    critic_params: Params  # stacked [num_critics, ...]
    target_actor_params: Params
    target_critic_params: Params
    actor_opt_state: optax.OptState  # per member, stacked
    critic_opt_state: optax.OptState
    num_updates: jax.Array  # int32
    ae_params: Params = struct.field(default_factory=dict)  # the autoencoder's ({} without one)
    ae_opt_state: optax.OptState = struct.field(default_factory=tuple)
    obs_stats: Any = None  # running observation mean / std (brax's running_statistics); None: not normalised
    # with agent.ae_target_tau: the autoencoder's Polyak copy that encodes the TD target's next states
    target_ae_params: Params = struct.field(default_factory=dict)
    # log of the factor on every step size (actor, critics, autoencoder): 0 (steps as configured)
    # until a rollback lowers it (train.rollback_step_factor); a checkpoint without it restores 0
    step_log_scale: jax.Array | None = None


def actor_learning_rate(agent) -> float | optax.Schedule:
    """The actor's Adam step size: ``agent.actor_learning_rate``, or its cosine decay to
    ``agent.actor_lr_final_fraction`` of it over the actor's first ``agent.actor_lr_decay_updates``
    updates (Adam's count advances only with the actor's own updates)."""
    if agent.actor_lr_decay_updates == 0:
        return agent.actor_learning_rate
    return optax.cosine_decay_schedule(agent.actor_learning_rate, agent.actor_lr_decay_updates,
                                       agent.actor_lr_final_fraction)  # fmt: skip


def scaled(updates, scale: jax.Array):
    """Optimiser updates times ``scale`` (the learner state's step factor)."""
    return jax.tree.map(lambda u: u * scale, updates)


def soft_update(target: Params, online: Params, tau: float) -> Params:
    return jax.tree.map(lambda t, o: t + tau * (o - t), target, online)


class Learner:
    """Static parts (networks, optimisers, hyperparameters); all state is in ``LearnerState``."""

    def __init__(
        self,
        networks: SD3Networks,
        agent,
        mesh: jax.sharding.Mesh | None = None,
        representation: Representation | None = None,
        transition_stride: int = 1,
    ):
        """``mesh``: a 1-D device mesh (axis ``"data"``) to shard each minibatch over (data-parallel);
        ``representation``: attention / autoencoder features (default: the observation itself);
        ``transition_stride``: buffer slots between an env's consecutive transitions (the env batch
        size), for ``agent.n_step`` returns."""
        self.networks = networks
        self.transition_stride = transition_stride
        self.agent = agent
        self.mesh = mesh
        self.representation = representation or Representation(networks.critic.obs_size, agent)
        if self.representation.feature_size != networks.critic.obs_size:
            raise ValueError("the networks' input size must be the representation's feature size (use make_learner)")
        self.actor_optimizer = optax.adam(actor_learning_rate(agent))
        self.critic_optimizer = optax.adam(agent.critic_learning_rate)
        self.ae_optimizer = optax.adam(agent.ae_learning_rate)
        self.actor_trains_ae = agent.ae_actor_gradient or agent.ae_paper_features
        self.target_encoder = agent.autoencoder and agent.ae_target_tau > 0
        self.penalty_scale = residual_penalty_scale(networks.actor.action_size, agent)

    def init(self, key: jax.Array) -> LearnerState:
        key, ae_key = jax.random.split(key)
        actor_params, critic_params = self.networks.init(key)
        ae_params = self.representation.init(ae_key)
        return LearnerState(
            actor_params,
            critic_params,
            actor_params,
            critic_params,
            jax.vmap(self.actor_optimizer.init)(actor_params),
            jax.vmap(self.critic_optimizer.init)(critic_params),
            jnp.zeros((), jnp.int32),
            ae_params,
            self.ae_optimizer.init(ae_params) if ae_params else (),
            self.representation.init_stats(),
            ae_params if self.target_encoder else {},
            jnp.zeros((), jnp.float32),
        )

    def update_stats(self, state: LearnerState, obs: jax.Array) -> LearnerState:
        """The observation statistics with a batch of new observations [B, O] added."""
        return state.replace(obs_stats=self.representation.update_stats(state.obs_stats, obs))

    def update(self, state: LearnerState, buffer: replay_buffer.ReplayBufferState, key: jax.Array):
        """One update: every group, each on its own minibatch sampled from ``buffer``."""
        update_actor = state.num_updates % self.agent.actor_delay == 0
        actor_trains = state.num_updates >= self.agent.actor_warmup_updates  # critics first
        nets = self.networks
        if nets.num_actors > 1:  # SD3: half i trains actor i and critic i, one half after the other

            def half(state, xs):
                index, half_key = xs
                return self._update_group(state, buffer, half_key, index, index, 1, update_actor, actor_trains)

            indices = jnp.arange(nets.num_actors)
            state, logs = jax.lax.scan(half, state, (indices, jax.random.split(key, nets.num_actors)))
            metrics = jax.tree.map(jnp.mean, logs)
        else:  # TD3 / DDPG: the actor with every critic
            state, metrics = self._update_group(state, buffer, key, 0, 0, nets.num_critics, update_actor, actor_trains)
        return state.replace(num_updates=state.num_updates + 1), metrics

    def _update_group(
        self, state, buffer, key, actor_index, critic_start, critic_count: int, update_actor, actor_trains=True
    ):
        """Critics [critic_start, +critic_count) on a fresh minibatch, then actor ``actor_index`` against
        critic ``actor_index``, then their targets (actor and targets only when ``update_actor``; the
        actor and its target not before ``agent.actor_warmup_updates``: ``actor_trains``)."""
        agent, nets, rep = self.agent, self.networks, self.representation
        batch_key, noise_key, pair_key = jax.random.split(key, 3)
        if agent.n_step > 1:
            batch = replay_buffer.sample_n_step(
                buffer, batch_key, agent.batch_size, agent.n_step, agent.gamma, self.transition_stride
            )
        else:
            batch = replay_buffer.sample(buffer, batch_key, agent.batch_size)
        batch = self._shard_batch(batch)
        ae_params, stats = state.ae_params, state.obs_stats
        # the same pairs reconstruct s and s'; features of s computed once (and pulled back once);
        # s' through the target encoder where there is one
        pairs = rep.sample_pairs(buffer, pair_key, agent.batch_size)
        next_ae = state.target_ae_params if self.target_encoder else ae_params
        next_features = jax.lax.stop_gradient(
            rep.features(next_ae, state.critic_params, batch.next_obs, pairs, nets, stats)
        )
        next_actor_features = jax.lax.stop_gradient(rep.actor_features(next_ae, batch.next_obs, next_features, stats))

        def obs_features_of(ae):  # -> ((critics' phi, actor's phi), x): x the encoder's input, what it reconstructs
            inputs = rep.inputs(ae, state.critic_params, batch.obs, pairs, nets, stats)
            features = rep.encode(ae, inputs)
            return (features, rep.actor_features(ae, batch.obs, features, stats)), inputs

        trains_ae = bool(ae_params)  # then the losses' gradients w.r.t. the features are needed
        if trains_ae:
            (obs_features, actor_features), features_vjp, ae_inputs = jax.vjp(obs_features_of, ae_params, has_aux=True)
        else:
            (obs_features, actor_features), _ = obs_features_of(ae_params)

        target_actor = member(take(state.target_actor_params, actor_index, 1), 0)
        targets = losses.target_values(
            target_actor,
            state.target_critic_params,
            batch._replace(next_obs=next_features),
            noise_key,
            nets,
            agent,
            next_actor_features,
        )

        def critic_objective(critics, obs):
            return losses.critic_loss(critics, batch._replace(obs=obs), targets, nets)

        critics = take(state.critic_params, critic_start, critic_count)
        critic_opt = take(state.critic_opt_state, critic_start, critic_count)
        critic_argnums = (0, 1) if trains_ae else 0
        (c_loss, q_mean), grads = jax.value_and_grad(critic_objective, critic_argnums, has_aux=True)(
            critics, obs_features
        )
        grads, d_obs_critic = grads if trains_ae else (grads, None)
        step_scale = jnp.exp(state.step_log_scale)  # exactly 1 unless a rollback lowered it
        updates, critic_opt = jax.vmap(self.critic_optimizer.update)(grads, critic_opt, critics)
        critics = optax.apply_updates(critics, scaled(updates, step_scale))
        critic_params = put(state.critic_params, critic_start, critics)

        residual = agent.base_controller != "none"
        # the actor's anchor: the reflex gait (a zero residual), or cloning: the buffer's actions, or
        # the reflex walker's at the stored states (agent.bc_labels reflex)
        clone_target = batch.action if batch.expert_action is None else batch.expert_action
        penalty, anchor = (agent.residual_penalty, 0.0) if residual else (agent.bc_weight, clone_target)
        clone_only = state.num_updates < agent.bc_warmup_updates if agent.bc_warmup_updates > 0 else False
        half_range = (nets.actor.high - nets.actor.low) / 2 * self.penalty_scale  # a residual's: residual_scale

        def actor_objective(actor, actor_obs, critic_obs):
            return losses.actor_loss(
                actor, scoring_critic, actor_obs, nets, penalty, half_range, anchor, clone_only, critic_obs
            )  # fmt: skip

        actor = member(take(state.actor_params, actor_index, 1), 0)
        actor_opt = member(take(state.actor_opt_state, actor_index, 1), 0)
        scoring_critic = member(take(critic_params, actor_index, 1), 0)
        actor_argnums = (0, 1, 2) if trains_ae else 0
        a_loss, a_grads = jax.value_and_grad(actor_objective, actor_argnums)(actor, actor_features, obs_features)
        a_grads, d_actor_obs, d_critic_obs = a_grads if trains_ae else (a_grads, None, None)
        log = {}
        if trains_ae:  # the autoencoder: reconstruction + the critic's (+ the actor's) gradients, own Adam
            r_loss, r_grads = jax.value_and_grad(rep.reconstruction_loss)(ae_params, jax.lax.stop_gradient(ae_inputs))
            d_features = jnp.zeros_like(obs_features)
            d_actor_features = jnp.zeros_like(actor_features)
            if agent.ae_critic_gradient:
                d_features = d_features + d_obs_critic
            if self.actor_trains_ae:
                actor_on = (update_actor & actor_trains).astype(jnp.float32)
                d_features = d_features + actor_on * d_critic_obs
                d_actor_features = d_actor_features + actor_on * d_actor_obs
            (feature_grads,) = features_vjp((d_features, d_actor_features))
            ae_grads = jax.tree.map(jnp.add, r_grads, feature_grads)
            ae_updates, ae_opt = self.ae_optimizer.update(ae_grads, state.ae_opt_state, ae_params)
            new_ae = optax.apply_updates(ae_params, scaled(ae_updates, step_scale))
            state = state.replace(ae_params=new_ae, ae_opt_state=ae_opt)
            if self.target_encoder:
                state = state.replace(target_ae_params=soft_update(state.target_ae_params, new_ae, agent.ae_target_tau))
            log["reconstruction_loss"] = r_loss
        a_updates, new_actor_opt = self.actor_optimizer.update(a_grads, actor_opt, actor)
        new_actor = optax.apply_updates(actor, scaled(a_updates, step_scale))
        new_target_actor = soft_update(target_actor, new_actor, agent.tau)
        old_target_critics = take(state.target_critic_params, critic_start, critic_count)
        new_target_critics = soft_update(old_target_critics, critics, agent.tau)
        if agent.actor_delay > 1:  # TD3: actor and targets move every actor_delay updates only
            new, old = (
                (new_actor, new_actor_opt, new_target_actor, new_target_critics),
                (actor, actor_opt, target_actor, old_target_critics),
            )
            new_actor, new_actor_opt, new_target_actor, new_target_critics = jax.tree.map(
                lambda n, o: jnp.where(update_actor, n, o), new, old
            )
        if agent.actor_warmup_updates > 0:
            new, old = (new_actor, new_actor_opt, new_target_actor), (actor, actor_opt, target_actor)
            new_actor, new_actor_opt, new_target_actor = jax.tree.map(
                lambda n, o: jnp.where(actor_trains, n, o), new, old
            )
        state = state.replace(
            critic_params=critic_params,
            critic_opt_state=put(state.critic_opt_state, critic_start, critic_opt),
            actor_params=put(state.actor_params, actor_index, stack1(new_actor)),
            actor_opt_state=put(state.actor_opt_state, actor_index, stack1(new_actor_opt)),
            target_actor_params=put(state.target_actor_params, actor_index, stack1(new_target_actor)),
            target_critic_params=put(state.target_critic_params, critic_start, new_target_critics),
        )
        log.update(critic_loss=c_loss, actor_loss=a_loss, q_mean=q_mean, target_mean=jnp.mean(targets))
        # what moves, update by update (issue 32's diagnosis): the gradients' global norms, the RMS
        # change of the actor's action on the batch by this update, and the actor input's RMS
        # (with an autoencoder its latent, whose scale nothing fixes)
        new_actions = nets.actor.apply(new_actor, actor_features)
        log.update(critic_grad_norm=optax.global_norm(grads), actor_grad_norm=optax.global_norm(a_grads),
                   actor_step=jnp.sqrt(jnp.mean((new_actions - nets.actor.apply(actor, actor_features)) ** 2)),
                   actor_input_rms=jnp.sqrt(jnp.mean(actor_features**2)))  # fmt: skip
        return state, {f"learner/{k}": v for k, v in log.items()}

    def _shard_batch(self, batch: replay_buffer.Transition) -> replay_buffer.Transition:
        if self.mesh is None or self.mesh.size == 1:
            return batch
        spec = jax.sharding.NamedSharding(self.mesh, jax.sharding.PartitionSpec("data"))
        return jax.lax.with_sharding_constraint(batch, spec)

    def policy(self, state: LearnerState, obs: jax.Array, pairs=None) -> jax.Array:
        """Deterministic action for obs [B, O]: the best actor by its own critic (SD3), on the
        representation's features (``pairs``: from ``representation.sample_pairs``, with attention)."""
        return self._best_action(state.actor_params, state.critic_params, *self._both_features(state, obs, pairs))

    def perturbed_policy(self, state: LearnerState, env_actor_params: Params, obs: jax.Array, pairs=None):
        """Per-env actors (parameter-space noise): env b acts with ``env_actor_params[b]`` (stacked
        members), scored by the clean critics. obs [B, O] -> [B, A]."""
        features, actor_features = self._both_features(state, obs, pairs)

        def one(actor_params, feature, actor_feature):
            return self._best_action(actor_params, state.critic_params, feature[None], actor_feature[None])[0]

        return jax.vmap(one)(env_actor_params, features, actor_features)

    def q_values(self, state: LearnerState, obs: jax.Array, action: jax.Array, pairs=None) -> jax.Array:
        """Every critic's Q of (obs [B, O], action [B, A]) on the representation's features: [critics, B]."""
        return self.networks.critics(state.critic_params, self.features(state, obs, pairs), action)

    def features(self, state: LearnerState, obs: jax.Array, pairs=None) -> jax.Array:
        """What the critics (and, unless ``agent.attention_actor`` is false, the actor) see for obs
        [B, O]: normalised, reconstructed, encoded."""
        rep = self.representation
        return rep.features(state.ae_params, state.critic_params, obs, pairs, self.networks, state.obs_stats)

    def _both_features(self, state: LearnerState, obs: jax.Array, pairs=None) -> tuple[jax.Array, jax.Array]:
        """(the critics' features, the actor's features) of obs [B, O]."""
        features = self.features(state, obs, pairs)
        return features, self.representation.actor_features(state.ae_params, obs, features, state.obs_stats)

    def _best_action(
        self, actor_params: Params, critic_params: Params, features: jax.Array, actor_features: jax.Array
    ) -> jax.Array:
        actions = self.networks.actors(actor_params, actor_features)  # [members, B, A]
        return _select(actions, self._choice(actions, critic_params, features))

    def _choice(self, actions: jax.Array, critic_params: Params, features: jax.Array) -> jax.Array:
        """[B] the acting actor per state: the one whose own critic scores its action highest."""
        if self.networks.num_actors == 1:
            return jnp.zeros(actions.shape[1], jnp.int32)
        scores = self.networks.critics_paired(
            member(critic_params, slice(0, self.networks.num_actors)), features, actions
        )
        return jnp.argmax(scores, axis=0)

    def perturbation_distance(self, state: LearnerState, perturbed_actor_params: Params, obs: jax.Array, pairs=None):
        """Plappert et al.'s action distance of a perturbation of the *current* actors on states
        obs [B, O]: sqrt(mean (pi(s) - pi~(s))^2), both taken from the actor the clean policy
        selects at each state, so a flip of SD3's choice between its two actors does not count."""
        features, actor_features = self._both_features(state, obs, pairs)
        clean = self.networks.actors(state.actor_params, actor_features)
        choice = self._choice(clean, state.critic_params, features)
        perturbed = self.networks.actors(perturbed_actor_params, actor_features)
        return param_noise.action_distance(_select(clean, choice), _select(perturbed, choice))

    def explore(self, state: LearnerState, obs: jax.Array, key: jax.Array, pairs=None) -> jax.Array:
        """The policy's action plus Gaussian exploration noise, clipped to the bounds."""
        low, high = self.networks.actor.low, self.networks.actor.high
        action = self.policy(state, obs, pairs)
        std = self.agent.exploration_noise * self.agent.noise_unit(low, high)
        return jnp.clip(action + std * jax.random.normal(key, action.shape), low, high)


def _select(actions: jax.Array, choice: jax.Array) -> jax.Array:
    """actions [members, B, A] at member choice[b] for each b: [B, A]."""
    return jnp.take_along_axis(actions, choice[None, :, None], axis=0)[0]


def residual_penalty_scale(action_size: int, agent) -> float | jax.Array:
    """Per action dimension, what the deviation of ``agent.residual_penalty`` divides by (besides
    the action's half range): 1, or with ``agent.exo_human_residual`` sqrt(n_part / n) for the 22
    excitation corrections and the exo commands, so that D is the excitations' mean squared
    deviation plus the exo commands': each part pulled as in its own stable set-up (the gait
    adjustment's 22 corrections, the exo-only command), not the exo commands diluted to 2 of 24."""
    if not agent.exo_human_residual:
        return 1.0
    from envs.l2m2019 import N_MUSCLES  # the actions: the 22 corrections, then the exo commands

    parts = jnp.array([N_MUSCLES] * N_MUSCLES + [action_size - N_MUSCLES] * (action_size - N_MUSCLES), jnp.float32)
    return jnp.sqrt(parts / action_size)


def make_learner(
    obs_size: int, action_size: int, agent, low: float, high: float, mesh=None, transition_stride: int = 1
) -> Learner:
    """The learner an ``AgentConfig`` asks for, networks sized to its representation's features."""
    representation = Representation(obs_size, agent)
    networks = make_networks(representation.feature_size, action_size, agent, low, high)
    return Learner(networks, agent, mesh, representation, transition_stride)

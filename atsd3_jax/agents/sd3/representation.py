"""What actor and critic see: the observation, AT_SD3's reconstructed state s'', and/or the
autoencoder's features phi(.) (Li et al. 2023 Sec. 6.2; SPEC.md "Agent").

``Representation.features(ae_params, critic_params, obs, pairs, networks, obs_stats)`` is used the
same way for acting and for the learner's s and s'. Observations are first normalised by the
running statistics ``obs_stats`` (``agent.normalize_observations``; the pairs' states too). With
attention, pairs (s_j, u_j) from the replay buffer are scored by a critic on the states' features,
Q_c(phi(s), u_j), with the scores' gradient stopped, and s'' = s + sum_j w_j s_j; with the
autoencoder, the features are the latent phi(s'') (or, in the paper code's reading, a 100-wide
decoder output of it), and the autoencoder reconstructs the same s'' it encodes. With
``agent.attention_actor`` false the actor sees phi(s) instead (``actor_features``); the critics
keep phi(s''). With none of these, features = obs and nothing is added to the computation.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.training.acme import running_statistics

from atsd3_jax.agents.sd3 import attention
from atsd3_jax.agents.sd3 import replay_buffer as rb
from atsd3_jax.agents.sd3.networks import Autoencoder, Params, SD3Networks, member

STD_MIN = 1e-2  # floor of the running std: features that hardly vary are not blown up


class Representation:
    """Static description (sizes and switches); its parameters live in ``LearnerState.ae_params``."""

    def __init__(self, obs_size: int, agent):
        self.agent = agent
        self.obs_size = obs_size
        self.attention = agent.attention
        # the actor's features differ from the critics': phi(s) against phi(s'')
        self.separate_actor_features = agent.attention and not agent.attention_actor
        self.autoencoder = None
        self.feature_size = obs_size  # what actor and critic see
        if agent.autoencoder:
            out = agent.ae_paper_feature_size if agent.ae_paper_features else obs_size
            self.autoencoder = Autoencoder(
                out,
                tuple(agent.ae_encoder_hidden),
                agent.ae_latent_size,
                tuple(agent.ae_decoder_hidden),
                agent.ae_latent_tanh,
            )
            self.feature_size = out if agent.ae_paper_features else agent.ae_latent_size

    def init_stats(self):
        """Running observation statistics before any data (None without normalisation)."""
        if not self.agent.normalize_observations:
            return None
        return running_statistics.init_state(jnp.zeros((self.obs_size,), jnp.float32))

    def update_stats(self, obs_stats, obs: jax.Array):
        """``obs_stats`` with a batch of observations [B, O] added (unchanged without normalisation)."""
        if obs_stats is None:
            return None
        return running_statistics.update(obs_stats, obs, std_min_value=STD_MIN)

    def normalize(self, obs_stats, obs: jax.Array) -> jax.Array:
        """(obs - mean) / std, clipped to +/- ``agent.observation_clip`` (obs as is without statistics)."""
        if obs_stats is None:
            return obs
        clip = self.agent.observation_clip or None
        return running_statistics.normalize(obs.astype(jnp.float32), obs_stats, max_abs_value=clip)

    def init(self, key: jax.Array) -> Params:
        if self.autoencoder is None:
            return {}
        return self.autoencoder.init(key, jnp.zeros((1, self.obs_size)))

    def encode(self, ae_params: Params, obs: jax.Array) -> jax.Array:
        """phi(obs): the latent, the paper code's decoder output, or obs itself."""
        if self.autoencoder is None:
            return obs
        if self.agent.ae_paper_features:
            return self.autoencoder.apply(ae_params, obs)
        return self.autoencoder.apply(ae_params, obs, method=Autoencoder.encode)

    def reconstruction_loss(self, ae_params: Params, obs: jax.Array) -> jax.Array:
        """Mean squared error of decode(encode(x)) against x, x the encoder's input (``inputs``; 0
        where there is nothing to reconstruct)."""
        if self.autoencoder is None or self.agent.ae_paper_features:
            return jnp.zeros(())
        return jnp.mean((self.autoencoder.apply(ae_params, obs) - obs) ** 2)

    def sample_pairs(self, buffer: rb.ReplayBufferState, key: jax.Array, batch_size: int):
        """The (s_j, u_j) pairs for a batch of states (None without attention)."""
        if not self.attention:
            return None
        per_state = None if self.agent.attention_shared_pairs else batch_size
        return attention.sample_pairs(buffer, key, self.agent.attention_pairs, per_state)

    def inputs(
        self, ae_params: Params, critic_params: Params, obs: jax.Array, pairs, networks: SD3Networks, obs_stats=None
    ) -> jax.Array:
        """What the encoder sees for obs [B, O]: the normalised s, or s'' with attention
        (``critic_params``: all critics, stacked; ``pairs`` from ``sample_pairs``)."""
        obs = self.normalize(obs_stats, obs)
        if self.attention:
            scorer = member(critic_params, self.agent.attention_critic)

            def score(states, actions):  # Q_c(phi(s), u_j): [B, n]
                return networks.critic.apply(scorer, self.encode(ae_params, states)[:, None, :], actions)

            pair_obs, pair_actions = pairs
            pair_obs = self.normalize(obs_stats, pair_obs)
            temperature = self.agent.attention_temperature
            obs = attention.reconstruct(obs, pair_obs, pair_actions, score, temperature).obs
        return obs

    def features(
        self, ae_params: Params, critic_params: Params, obs: jax.Array, pairs, networks: SD3Networks, obs_stats=None
    ) -> jax.Array:
        """phi(inputs(...)): what the critics see (and the actor, unless ``agent.attention_actor`` is false)."""
        return self.encode(ae_params, self.inputs(ae_params, critic_params, obs, pairs, networks, obs_stats))

    def actor_features(self, ae_params: Params, obs: jax.Array, critic_features: jax.Array, obs_stats=None):
        """What the actor sees for obs [B, O]: ``critic_features`` (phi(s''), the paper's), or phi(s)
        of the normalised obs where the reconstruction is kept out of the actor's input."""
        if not self.separate_actor_features:
            return critic_features
        return self.encode(ae_params, self.normalize(obs_stats, obs))

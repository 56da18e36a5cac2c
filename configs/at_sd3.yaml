# AT_SD3 in paper mode (acting in the 22 excitations of the 3-D leg, from scratch), the Fig. 8
# preset. Until 2026-12-18 this was the default run; `atsd3 train` now runs gait adjustment
# (configs/default.yaml), the best set-up that fits its budget.
# AT_SD3: SD3 + key-value attention state reconstruction (n = 10 pairs, critic 1 scores, gradient
# stopped) + the autoencoder + parameter-space noise (layer norm in the actor, sigma_0 1.55,
# delta 0.001, alpha 1.05: Table 2), which replaces the Gaussian action noise. Learner settings:
# Table 2. Train sizes: the project's CPU budget (about 30 min on 2 cores), not the paper's: 500,000
# transitions with a 500,000-transition buffer instead of Table 2's 5e6 (this file's train section
# is the presets' train sizes, atsd3_jax.config.presets). Every algorithm preset (sd3_ae, sd3, td3,
# ddpg, ppo) and the default run use these train sizes too; at_sd3_paper.yaml is the longer run
# with Table 2's buffer.
env_name: l2m2019
agent:
  algorithm: sd3
  attention: true
  attention_pairs: 10
  autoencoder: true
  actor_layer_norm: true
  param_noise: true
train:
  num_envs: 32
  steps_per_chunk: 50
  replay_ratio: 0.03125  # updates per transition: 1 per batched step of the 32 envs
  total_env_steps: 500000
  buffer_capacity: 500000
  eval_every_chunks: 25

# SD3_AE (the paper's ablation): SD3 on the autoencoder's latent (Table 2: 256-128-64-32-16 -> 3 -> 16-32-64),
# no attention. The critic's gradient trains the encoder, the actor's does not (SAC-AE style).
env_name: l2m2019
agent:
  algorithm: sd3
  autoencoder: true
train:  # the presets' train sizes (configs/at_sd3.yaml), so Fig. 8 comparisons are like-for-like
  num_envs: 32
  steps_per_chunk: 50
  replay_ratio: 0.03125  # updates per transition: 1 per batched step of the 32 envs
  total_env_steps: 500000
  buffer_capacity: 500000
  eval_every_chunks: 25

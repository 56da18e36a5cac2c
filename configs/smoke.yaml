# A tiny AT_SD3 run on the leg for smoke tests: small nets and batches, a few short chunks.
env_name: l2m2019
agent:
  algorithm: sd3
  attention: true
  autoencoder: true
  actor_layer_norm: true
  param_noise: true
  param_noise_interval: 5
  batch_size: 32
  actor_hidden: [64, 64]
  critic_hidden: [64, 64]
train:
  num_envs: 4
  steps_per_chunk: 10
  replay_ratio: 0.25  # 1 update per batched step of the 4 envs
  total_env_steps: 160
  warmup_transitions: 40
  buffer_capacity: 2000
  eval_envs: 2
  eval_max_steps: 50

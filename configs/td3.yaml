# TD3 (Fujimoto et al. 2018): clipped double Q, target smoothing, actor and targets every 2nd update.
env_name: l2m2019
agent:
  algorithm: td3
train:  # the presets' train sizes (configs/at_sd3.yaml), so Fig. 8 comparisons are like-for-like
  num_envs: 32
  steps_per_chunk: 50
  replay_ratio: 0.03125  # updates per transition: 1 per batched step of the 32 envs
  total_env_steps: 500000
  buffer_capacity: 500000
  eval_every_chunks: 25

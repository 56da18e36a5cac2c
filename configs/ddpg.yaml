# DDPG: one actor, one critic, no target smoothing. Learning rate: Table 2's DDPG row (0.01; the
# other methods use 0.0001).
env_name: l2m2019
agent:
  algorithm: ddpg
  actor_learning_rate: 0.01  # Table 2 (DDPG)
  critic_learning_rate: 0.01  # Table 2 (DDPG)
train:  # the presets' train sizes (configs/at_sd3.yaml), so Fig. 8 comparisons are like-for-like
  num_envs: 32
  steps_per_chunk: 50
  replay_ratio: 0.03125  # updates per transition: 1 per batched step of the 32 envs
  total_env_steps: 500000
  buffer_capacity: 500000
  eval_every_chunks: 25

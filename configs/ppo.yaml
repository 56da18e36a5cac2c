# PPO (brax.training.agents.ppo) on the leg: the paper's Fig. 8 on-policy baseline. The env batch,
# run length and evaluation come from `train`; PPO's own settings from `ppo` (see `atsd3 train --help`).
env_name: l2m2019
agent:
  algorithm: ppo
train:
  num_envs: 32
  total_env_steps: 1000000
ppo:
  learning_rate: 0.0003
  entropy_cost: 0.01
  unroll_length: 20
  batch_size: 64
  num_minibatches: 8
  num_updates_per_batch: 4
  num_evals: 20

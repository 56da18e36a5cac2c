# PPO (brax.training.agents.ppo) on the leg: the paper's Fig. 8 on-policy baseline. The env batch,
# run length and evaluation come from `train`; PPO's own settings from `ppo` (see `atsd3 train --help`).
# Train sizes: the presets' (configs/at_sd3.yaml) where PPO reads them: 32 envs, 500,000
# transitions. train.steps_per_chunk, buffer_capacity, eval_every_chunks and warmup_transitions are
# not stated: brax PPO has no replay buffer, no warm-up and no chunks (it rolls out in iterations of
# ppo.batch_size * ppo.num_minibatches * ppo.unroll_length transitions and evaluates
# ppo.num_evals times).
env_name: l2m2019
agent:
  algorithm: ppo
train:
  num_envs: 32
  total_env_steps: 500000
ppo:
  learning_rate: 0.0001  # Table 2 (PPO)
  entropy_cost: 0.01
  unroll_length: 20
  batch_size: 64
  num_minibatches: 8
  num_updates_per_batch: 4
  num_evals: 20

# Issue 31, route 1 on-policy: brax PPO over the 3-D steering reflex walker
# (benchmarks/results/reflex/r3d_steer2: 0 of 16 walk, 4.54 s mean survival), its actions offsets in
# [-0.1, 0.1] to the controller's 52 parameters (agent.residual_space: reflex_params), each held
# for two control steps (agent.action_repeat: 2). SD3's off-policy residuals trained on 0.25-1.1 M
# transitions in 82-100 min (50-190 transitions/s with their updates); PPO takes about 1,000
# decisions/s here (2,000 control steps/s) on 256 envs over both cores, so the same wall time
# trains on ten times more experience. Reward: L2M2019's, without the gait term.
# Measured (2026-12-22, 1,249,280 decisions, 47 min partly shared): the deterministic evaluation's mean
# episode (16 envs) 4.03 s -> 5.47 s at 942 k decisions, 5.10 s at the last; no 10 s episode yet.
#   atsd3 train --cpu-devices 2 --config configs/ppo_residual_3d.yaml --run-dir runs/ppo_residual_3d
#   atsd3 train --cpu-devices 2 --resume runs/ppo_residual_3d        # continue after a stop
env_name: l2m2019
env:
  model: 3d
  difficulty: 0
  init_pose: [1.7, 0.0, 0.9023245653983966, 0.20123038812855829,
              0.0, -0.6952390849304798, -0.3231075259785814, 0.1709011708233401,
              0.0, -0.05282323914341899, -0.8041966456860847, -0.17453292519943295]
  init_qpos_noise: 0.02
  gait_reward: false
agent:
  algorithm: ppo
  base_controller: reflex
  base_params: benchmarks/results/reflex/r3d_steer2/params_best.txt
  base_mode: 3d_steer
  base_fix_quirks: true       # as the steering search ran it (es.fix_quirks: true)
  residual_space: reflex_params
  residual_scale: 0.1
  residual_penalty: 0.4
  action_repeat: 2
train:
  num_envs: 256
  total_env_steps: 12000000
  eval_envs: 16
  keep_checkpoints: 3
ppo:
  learning_rate: 0.0003
  entropy_cost: 0.001
  discounting: 0.99
  unroll_length: 20
  batch_size: 256
  num_minibatches: 4
  num_updates_per_batch: 4
  num_evals: 40

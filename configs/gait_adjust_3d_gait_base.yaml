# Issue 33, the two-stage route's second stage: configs/gait_adjust_3d.yaml's AT_SD3 (R_b + R_g, the
# actions offsetting the 3d_yaw controller's 56 reflex parameters) over the gait search's best instead
# of the stage-2 walker: benchmarks/results/reflex/walk3d_gait (CMA-ES with the gait in the fitness on
# fixed starts, 62.3 min: 13 of 16 walk 10 s, RMSE 2.53 / 0.80 / 2.37 / 1.34 SD, 0.89x / 0.76x / 0.86x /
# 0.89x walk3d's). Everything else as gait_adjust_3d.yaml, so that the base is what differs. The
# route's 3 h: 62.3 min of CMA-ES, so train.time_budget_s is the 117.7 min left.
#   atsd3 train --cpu-devices 2 --config configs/gait_adjust_3d_gait_base.yaml --run-dir runs/adjust3d_gait_base
#   atsd3 train --cpu-devices 2 --resume runs/adjust3d_gait_base          # continue after a stop
#   atsd3 evaluate runs/adjust3d_gait_base --episodes 16
# Measured (runs/adjust3d_gait_base, the 117.7 min on this 2-core machine, 585,600 transitions,
# 2026-12-25; the last checkpoint): 11 of 16 walk 10 s at 1.36 m/s, RMSE 2.70 / 0.78 / 2.45 / 1.35 SD,
# 1.07x / 0.98x / 1.03x / 1.01x the base's; best/ is the first evaluation's, the base itself
# (benchmarks/HISTORY.md section 31).
env_name: l2m2019
env:
  model: 3d
  difficulty: 0               # a constant 1.4 m/s target
  init_pose: [1.7, 0.0, 0.9023245653983966, 0.20123038812855829,
              0.0, -0.6952390849304798, -0.3231075259785814, 0.1709011708233401,
              0.0, -0.05282323914341899, -0.8041966456860847, -0.17453292519943295]
  init_qpos_noise: 0.02
  gait_reward: true
agent:
  algorithm: sd3
  attention: true
  attention_pairs: 10
  autoencoder: true
  actor_layer_norm: true
  param_noise: true
  param_noise_sigma: 0.02
  param_noise_interval: 10
  critic_layer_norm: true
  base_controller: reflex
  base_params: benchmarks/results/reflex/walk3d_gait/params_best.txt
  base_mode: 3d_yaw
  base_fix_quirks: true       # as the walker's search ran it (es.fix_quirks: true)
  residual_space: reflex_params
  residual_scale: 0.2
  residual_penalty: 0.4
  actor_warmup_updates: 5000
train:
  num_envs: 32
  steps_per_chunk: 50
  replay_ratio: 0.125
  warmup_transitions: 10000
  warmup_actions: policy
  total_env_steps: 4000000
  time_budget_s: 7062         # the route's 3 h less the CMA-ES stage's 62.3 min, over several --resume sessions
  buffer_capacity: 1000000
  eval_every_chunks: 25
  eval_envs: 4
  checkpoint_every_chunks: 25
  keep_checkpoints: 2
  keep_best: true
  best_by: gait

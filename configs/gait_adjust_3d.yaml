# Issue 33, Table 4 in 3-D: AT_SD3 adjusting the 3-D walker's gait towards Schwartz 2008 on the
# paper's four joints (hip ad/abduction, hip flexion, knee, ankle). The base is the 3-D walker of
# stage 2 (benchmarks/results/reflex/walk3d_stage2, shipped then: the 3d_yaw controller, 14 of 16
# walk 10 s; its gait RMSE 2.92 / 1.10 / 2.91 / 1.55 SD, Table 3). As
# configs/gait_adjust_modulation.yaml, the planar leg's best (0.79x / 0.83x / 0.98x): the actions offset the controller's 56 parameters at
# every step (agent.residual_space: reflex_params), starting at 0, pulled towards 0
# (agent.residual_penalty), learnt from R_b + R_g with the hip ad/abduction term now live.
# best/ keeps the most episodes walking, then the lowest gait RMSE.
#   atsd3 train --cpu-devices 2 --config configs/gait_adjust_3d.yaml --run-dir runs/adjust3d
#   atsd3 train --cpu-devices 2 --resume runs/adjust3d          # continue after a stop
#   atsd3 evaluate runs/adjust3d --checkpoint best --episodes 16
# Measured (runs/adjust3d, the 3 h on this 2-core machine, 860,800 transitions, 2026-12-23/24; the
# last checkpoint, benchmarks/results/adjust3d): 14 of 16 walk 10 s at 1.24 m/s, RMSE 0.98 / 0.99 /
# 0.99 / 0.99x the walker's, 6 of 8 in OpenSim; the residual shrank to 0.009 of its 0.2 bound
# (benchmarks/HISTORY.md section 21). best/ (4-episode evaluations) walks 9 of 16.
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
  base_params: benchmarks/results/reflex/walk3d_stage2/params_best.txt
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
  time_budget_s: 10800        # the issue's 3 h on 2 CPU cores, over several --resume sessions
  buffer_capacity: 1000000
  eval_every_chunks: 25
  eval_envs: 4
  checkpoint_every_chunks: 25
  keep_checkpoints: 2
  keep_best: true
  best_by: gait

# Issue 33, the two-stage route's second stage with a wider bound on the knee and ankle targets:
# configs/gait_adjust_3d_gait_base.yaml (AT_SD3 over reflex/walk3d_gait, offsets in [-0.2, 0.2] to the
# 3d_yaw controller's 56 parameters at every step) with the four angle targets of the knee and ankle
# (knee_sw_tgt, knee_tgt, knee_off_st, ankle_tgt) offset up to 1.0 parameter unit each
# (agent.residual_wide_params): 20, 15, 10 and 20 deg, where 0.2 allows 4, 3, 2 and 4. The walker's
# knee is 2.4 SD off the normative band (a straight stance knee, 90 deg of swing flexion against 60),
# more than 0.2 of the targets can move. Everything else as gait_adjust_3d_gait_base.yaml.
#   atsd3 train --cpu-devices 2 --config configs/gait_adjust_3d_wide.yaml --run-dir runs/adjust3d_wide
#   atsd3 train --cpu-devices 2 --resume runs/adjust3d_wide          # continue after a stop
#   atsd3 evaluate runs/adjust3d_wide --episodes 16
# Measured (runs/adjust3d_wide, the 117.7 min on this 2-core machine, 657,600 transitions,
# 2026-12-25; the last checkpoint): 7 of 16 walk 10 s at 1.37 m/s, RMSE 2.71 / 0.76 / 2.52 / 1.37 SD,
# 1.07x / 0.95x / 1.06x / 1.02x the base's (the 0.2 bound: 11 of 16, 1.07x / 0.98x / 1.03x / 1.01x);
# best/ is the first evaluation's, the base's (benchmarks/HISTORY.md section 32).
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
  residual_wide_params: [knee_sw_tgt, knee_tgt, knee_off_st, ankle_tgt]
  residual_wide_scale: 1.0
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

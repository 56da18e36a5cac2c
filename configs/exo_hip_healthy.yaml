# Learned hip assistance that saves metabolic cost (issue 15; Luo et al. 2024's set-up): the healthy
# planar leg walked by the reflex controller (params_2D_pace), with a bilateral hip exoskeleton
# (peak 60 N m, 1000 N m/s, 3.5 kg at the pelvis and 2.5 kg per thigh). AT_SD3 commands the two exo
# torques alone, starting at no torque, rewarded for R_b + R_g and against the muscles' metabolic
# proxy (env.w_metabolic: volume-weighted activation squared).
#   atsd3 train --config configs/exo_hip_healthy.yaml --run-dir runs/exo_hip_healthy
#   atsd3 evaluate runs/exo_hip_healthy --episodes 16
# Unassisted (the reflex walker alone, no exoskeleton):
#   atsd3 train --config configs/reflex_planar.yaml es.init_params=params_2D_pace env.init_qpos_noise=0.02 --run-dir runs/unassisted_healthy
#   atsd3 evaluate runs/unassisted_healthy --episodes 16
env_name: l2m2019
env:
  model: planar
  difficulty: 0               # a constant 1.4 m/s target
  init_pose: [1.7, 0.0, 0.9023245653983966, 0.20123038812855829,
              0.0, -0.6952390849304798, -0.3231075259785814, 0.1709011708233401,
              0.0, -0.05282323914341899, -0.8041966456860847, -0.17453292519943295]
  init_qpos_noise: 0.02
  gait_reward: true
  patient: healthy
  exo: hip
  w_metabolic: 2.0            # -2 x the metabolic proxy per step (about -0.04 to -0.1 while walking)
  w_exo_torque: 0.01          # a small price on torque: assistance only where it pays
agent:
  algorithm: sd3
  attention: true
  attention_pairs: 10
  autoencoder: true
  actor_layer_norm: true
  critic_layer_norm: true
  param_noise: true
  param_noise_sigma: 0.02     # sigma adapts from here towards delta = 0.001
  param_noise_interval: 10
  base_controller: reflex     # with env.exo: the reflex drives the muscles, the policy the exoskeleton
  base_params: params_2D_pace
  base_mode: 2d
  residual_penalty: 0.4       # the pull towards no torque (TD3+BC form; at 0.1 the walker fell, benchmarks/HISTORY.md section 10)
  exo_command_scale: 0.25     # commands up to 0.25 x 60 = 15 N m: corrections small enough for the reflex walker
  actor_warmup_updates: 5000  # the critics learn the unassisted gait's values before the actor moves
train:
  num_envs: 32
  steps_per_chunk: 50
  replay_ratio: 0.125         # 4 updates per batched step
  warmup_transitions: 10000
  warmup_actions: policy      # the warm-up explores around no torque
  total_env_steps: 2000000    # the run ends at train.time_budget_s first
  time_budget_s: 7200         # the issue's 2 h budget on 2 CPU cores
  buffer_capacity: 1000000
  eval_every_chunks: 25
  eval_envs: 4
  checkpoint_every_chunks: 25

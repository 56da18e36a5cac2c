# Gait adjustment (issue 14): AT_SD3 as a residual over osim-rl's reflex walker on the planar leg.
# The reflex controller walks by itself: its gait is the "unadjusted" one (the paper's Table 3).
# Its parameters: params_2D_pace, the robust walker found by CMA-ES from params_2D with excitation
# noise and the pace fitness (records in benchmarks/results/reflex/planar_pace): 16 of 16 episodes
# walk 10 s at 1.39 m/s, and it walks under 0.01 of excitation noise, where params_2D falls within
# 2 s (benchmarks/HISTORY.md section 9). The policy adds corrections in [-0.1, 0.1] to its 22
# excitations (atsd3_jax.agents.residual), starting at 0, and learns from R_b + R_g which corrections bring
# the joint angles towards the Schwartz 2008 curves (Table 4). Reset: osim-rl's example pose with
# joint-angle noise (std 0.02 rad), so evaluation episodes differ. The planar leg's hip adduction
# is locked at 0: its curve cannot be adjusted here.
#   atsd3 train --config configs/gait_adjust_planar.yaml --run-dir runs/gait_adjust_planar
#   atsd3 evaluate runs/gait_adjust_planar --episodes 16
env_name: l2m2019
env:
  model: planar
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
  param_noise_sigma: 0.02     # not Table 2's 1.55: that saturates every correction and topples the
                              # walker; sigma adapts from here (up or down) towards delta = 0.001
  param_noise_interval: 10    # adapt every 320 transitions
  critic_layer_norm: true
  base_controller: reflex
  base_params: params_2D_pace
  base_mode: 2d
  residual_scale: 0.1
  residual_penalty: 0.4       # the pull towards the reflex gait (TD3+BC's form, its alpha = 2.5)
  actor_warmup_updates: 5000  # the critics learn the reflex gait's values before the actor moves
train:
  num_envs: 32
  steps_per_chunk: 50
  replay_ratio: 0.125         # 4 updates per batched step
  warmup_transitions: 10000
  warmup_actions: policy      # the warm-up explores the reflex gait, not uniform corrections
  total_env_steps: 2000000    # the run ends at train.time_budget_s first
  time_budget_s: 7200         # the issue's 2 h budget on 2 CPU cores
  buffer_capacity: 1000000
  eval_every_chunks: 25
  eval_envs: 4
  checkpoint_every_chunks: 25

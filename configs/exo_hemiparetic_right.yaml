# Learned assistance of the paretic leg after a stroke (issue 15): the planar leg with the
# hemiparetic_right patient (right leg at 50 % strength, 20 ms late, 1.5x slower activation, spastic
# plantarflexors; envs/patient_config.py) walked by its own per-leg reflex walker
# (params_2D_hemiparetic_right, CMA-ES with es.per_leg; atsd3_jax/data/README.md), with a
# hip-knee-ankle exoskeleton on the right leg only (3.5 kg pelvis, 2.5 thigh, 2.0 shank, 0.5 foot).
# No strength-restoring base: that walker's gains are tuned to the weak leg, and bases of 0.4 and
# 0.8 topple it (benchmarks/exo_assist_sweep.py). AT_SD3 commands the three right-leg exo torques,
# starting at 0; R_g rewards both legs for the normative curves and w_step_symmetry penalises
# unequal steps (the target's measure).
#   atsd3 train --config configs/exo_hemiparetic_right.yaml --run-dir runs/exo_hemiparetic_right
#   atsd3 evaluate runs/exo_hemiparetic_right --episodes 16
# The unassisted patient (its own walker, no exoskeleton; benchmarks/results/reflex/hemiparetic_right):
#   atsd3 train --config configs/reflex_planar_robust.yaml --run-dir runs/reflex_hemiparetic_right env.patient=hemiparetic_right es.init_params=params_2D_pace es.per_leg=true es.fitness=pace es.episodes=8 es.noise_free_episodes=4 es.generations=300
#   atsd3 evaluate runs/reflex_hemiparetic_right --episodes 16
env_name: l2m2019
env:
  model: planar
  difficulty: 0               # a constant 1.4 m/s target
  init_pose: [1.7, 0.0, 0.9023245653983966, 0.20123038812855829,
              0.0, -0.6952390849304798, -0.3231075259785814, 0.1709011708233401,
              0.0, -0.05282323914341899, -0.8041966456860847, -0.17453292519943295]
  init_qpos_noise: 0.02
  gait_reward: true
  patient: hemiparetic_right
  exo: hip_knee_ankle
  exo.side: r
  exo.strength_assist_gain: 0.0  # no base torque: the patient's own walker is tuned to its weak leg (0.4 and 0.8 topple it)
  w_exo_torque: 0.01          # a small price on torque: assistance only where it pays
  w_step_symmetry: 10.0       # -10 x the step-length symmetry index at each heel strike (the target's measure)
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
  base_params: params_2D_hemiparetic_right
  base_mode: 2d
  residual_penalty: 0.4       # the actor's pull towards no torque (TD3+BC's form)
  exo_command_scale: 0.25     # commands up to 0.25 x peak (15, 15, 20 N m), as the hip run's stable setting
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

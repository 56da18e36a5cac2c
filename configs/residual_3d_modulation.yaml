# Issue 31, route 1 in the reflex-parameter space: AT_SD3 over the 3-D steering reflex walker
# (benchmarks/results/reflex/r3d_steer2: 0 of 16 walk, 4.54 s mean survival), its actions offsets
# to the controller's 52 parameters at every step (agent.residual_space: reflex_params), as
# configs/gait_adjust_modulation.yaml does on the planar leg. The excitation residual of
# configs/residual_3d.yaml did not raise survival (4.69 s at its best); a state-dependent modulation
# of the reflexes (gains, placement targets, the steering terms) is the larger lever: the policy sees
# the yaw rate and the target map, and can retune the frontal-plane reflexes stride by stride.
# Reward: L2M2019's, no gait term. best/ keeps the highest evaluation return.
# Measured (2026-12-22, 244,800 transitions, 82 min on 2 cores partly shared): the best evaluation's
# policy walks 0 of 16 episodes, 4.08 s mean survival, 1.13 m/s (the base walker alone: 4.54 s).
#   atsd3 train --cpu-devices 2 --config configs/residual_3d_modulation.yaml --run-dir runs/residual_3d_mod
#   atsd3 train --cpu-devices 2 --resume runs/residual_3d_mod          # continue after a stop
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
  base_params: benchmarks/results/reflex/r3d_steer2/params_best.txt
  base_mode: 3d_steer
  base_fix_quirks: true       # as the steering search ran it (es.fix_quirks: true)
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

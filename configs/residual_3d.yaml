# Issue 31, route 1: residual RL over the 3-D steering reflex walker. AT_SD3 (the default run's
# learner) adds corrections in [-0.1, 0.1] to the excitations of the 3d_steer reflex controller with
# the steering search's best parameters (benchmarks/results/reflex/r3d_steer2: 0 of 16 walk, 4.54 s
# mean survival). The policy sees what the reflex ignores: the yaw rate and the target-velocity map.
# Reward: L2M2019's (alive, footsteps, the body-frame velocity error at each footstep), no gait term:
# the aim is staying up and on heading. The residual's size and its pull to the reflex gait are the
# default run's: with [-0.2, 0.2] and a pull of 0.1 the actor toppled the walker as soon as it moved
# (episodes of 6 s -> 0.8 s; benchmarks/HISTORY.md section 12). The critics learn 5,000 updates first.
# Measured (2026-12-21, 1,104,000 transitions, 6,000 s on 2 shared cores): the best evaluation's policy
# walks 0 of 16 episodes, 4.69 s mean survival, 1.11 m/s (the base walker alone: 4.54 s); the last, 4.25 s.
#   atsd3 train --cpu-devices 2 --config configs/residual_3d.yaml --run-dir runs/residual_3d
#   atsd3 train --cpu-devices 2 --resume runs/residual_3d          # continue after a stop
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
  base_controller: reflex
  base_params: benchmarks/results/reflex/r3d_steer2/params_best.txt
  base_mode: 3d_steer
  base_fix_quirks: true       # as the steering search ran it (es.fix_quirks: true)
  residual_scale: 0.1
  residual_penalty: 0.4
  actor_warmup_updates: 5000
train:
  num_envs: 32
  steps_per_chunk: 50
  replay_ratio: 0.03125
  warmup_actions: policy
  total_env_steps: 4000000
  buffer_capacity: 1000000
  eval_every_chunks: 25
  keep_best: true
  checkpoint_every_chunks: 25
  keep_checkpoints: 2

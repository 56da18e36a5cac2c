# CMA-ES over the steering extension of the 3-D reflex controller (es.controller 3d_steer: osim-rl's
# 46 parameters plus 6 gains of heading-error and yaw-rate feedback into the swing leg's sagittal and
# frontal placement targets and the stance roll target; atsd3_jax.agents.reflex). The 3-D leg has no hip
# rotation and osim-rl's controller senses no yaw: params_3D_cmaes drifts off its heading and falls
# (benchmarks/HISTORY.md section 8). Start: params_3D_cmaes with the six gains at 0 (that is the 3d
# controller exactly). Stage 1 (this preset) moves the six gains alone; stage 2 moves all 52 from
# stage 1's mean (measured 2026-12-21: 0 of 16 walk, 4.54 s mean survival; benchmarks/HISTORY.md section 11):
#   atsd3 train --cpu-devices 2 --config configs/reflex_3d_steer.yaml --run-dir runs/r3d_steer1
#   atsd3 train --cpu-devices 2 --config configs/reflex_3d_steer.yaml --run-dir runs/r3d_steer2 \
#       es.init_params=runs/r3d_steer1/params_mean.txt es.optimise=all es.sigma=0.05 es.population=32 \
#       es.episodes=4 es.yaw_weight=0.3 es.generations=2000
#   atsd3 train --cpu-devices 2 --resume runs/r3d_steer2             # continue a stopped run (not a record)
env_name: l2m2019
env:
  model: 3d
  difficulty: 0
  gait_reward: false
  init_qpos_noise: 0.02
  init_pose: [1.7, 0.0, 0.9023245653983966, 0.20123038812855829,
              0.0, -0.6952390849304798, -0.3231075259785814, 0.1709011708233401,
              0.0, -0.05282323914341899, -0.8041966456860847, -0.17453292519943295]
agent:
  algorithm: cmaes
es:
  controller: 3d_steer
  fix_quirks: true
  init_params: params_3D_cmaes
  optimise: steering
  generations: 60
  population: 16
  sigma: 0.5
  episodes: 4
  episode_seconds: 10.0
  fitness: return
train:
  seed: 0
  checkpoint_every_chunks: 10
  keep_checkpoints: 2

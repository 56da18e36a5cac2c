# Issue 33, a base controller with more freedom than the reflexes give: CMA-ES over the 3d_phase
# controller's 55 phase offsets alone (the 3d_yaw walker's 56 parameters held), a constant
# excitation added to each of the 11 muscles in each of five parts of the gait cycle (loading,
# single support, pre-swing, early and late swing; atsd3_jax.agents.reflex), from the 3-D gait
# search's best (benchmarks/results/reflex/walk3d_gait) with the offsets at 0. The reflex gait's
# distance from Schwartz 2008 is in its structure (the knee hyperextended in stance where the
# curve flexes 17 deg, over-flexed in swing, no plantarflexion at push-off, the swing hip
# adducted): each of those is an excitation in one part of the cycle. The fitness is the heavy
# gait search's (configs/reflex_3d_gait_heavy.yaml: the gait charged 0.6 per SD^2 per second).
#   atsd3 train --cpu-devices 2 --config configs/reflex_3d_phase.yaml --run-dir runs/reflex_3d_phase
#   atsd3 train --cpu-devices 2 --resume runs/reflex_3d_phase        # continue after a stop
#   atsd3 evaluate runs/reflex_3d_phase --episodes 16
# Measured (2026-12-25, 69 generations, 86.3 min, stopped, resumable): the population's gait RMSE
# 2.70 -> 2.57 SD, full episodes 60 -> 78 %; its best walks 12 of 16 at 0.02 rad, RMSE 2.46 / 0.74 /
# 2.25 / 1.35 SD (0.86x / 0.71x / 0.82x / 0.90x walk3d's; benchmarks/HISTORY.md section 33).
env_name: l2m2019
env:
  model: 3d
  difficulty: 0               # a constant 1.4 m/s target
  gait_reward: false
  init_qpos_noise: 0.03
  init_pose: [1.7, 0.0, 0.9023245653983966, 0.20123038812855829,
              0.0, -0.6952390849304798, -0.3231075259785814, 0.1709011708233401,
              0.0, -0.05282323914341899, -0.8041966456860847, -0.17453292519943295]
agent:
  algorithm: cmaes
es:
  controller: 3d_phase
  fix_quirks: true
  init_params: benchmarks/results/reflex/walk3d_gait/params_best.txt   # 56 values: the offsets start at 0
  optimise: phase
  population: 16
  sigma: 0.05                 # 0.005 excitation per offset (at 0.3 every candidate fell within 1.6 s)
  generations: 150
  episodes: 16
  fixed_episodes: true
  episode_seconds: 10.0
  fitness: pace               # travel up to 1.4 m/s x time alive, + 1 per second alive (at most 24)
  alive_weight: 1.0
  gait_weight: 0.6            # x 10 s: about 37 at 6.2 SD^2, fallen or not
  gait_per_second: true
train:
  seed: 12
  checkpoint_every_chunks: 5
  keep_checkpoints: 2

# Issue 33, the two-stage route's first stage, third try: configs/reflex_3d_gait_fixed.yaml's search
# continued from its generation-75 mean (benchmarks/results/reflex/walk3d_gait/stage1_mean_gen75.txt,
# 75 generations from walk3d on 16 fixed starts), with the gait charged per second alive
# (es.gait_per_second): the integral of the first try made a fall cut the gait's cost (a second
# less of walking cost 2.4 of fitness, less the second's 0.15 x 6.2 SD^2 of gait), and its means
# walked fewer fresh starts as their gait improved (generation 70: 9 of 16 on atsd3 evaluate's
# starts against walk3d's 15, 27 of 32 on benchmarks/yaw_diagnosis.py's against 30). New fixed
# starts (seed 10) so that the walker is not picked on the starts it was searched on.
#   atsd3 train --cpu-devices 2 --config configs/reflex_3d_gait_per_second.yaml --run-dir runs/reflex_3d_gait_per_second
#   atsd3 train --cpu-devices 2 --resume runs/reflex_3d_gait_per_second   # continue after a stop
#   atsd3 evaluate runs/reflex_3d_gait_per_second --episodes 16
# Measured (2026-12-25, 59 generations, 54.1 min): flat, the population's gait RMSE 2.71 -> 2.66 SD;
# its best walks 12 of 16 at 0.02 rad, its mean 13 of 16, RMSE 2.89-2.91 / 0.81-0.82 / 2.37-2.38 /
# 1.41-1.43 SD: no better than its start (benchmarks/HISTORY.md section 30).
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
  controller: 3d_yaw
  fix_quirks: true
  init_params: benchmarks/results/reflex/walk3d_gait/stage1_mean_gen75.txt
  optimise: all
  population: 16
  sigma: 0.02
  generations: 100
  episodes: 16
  fixed_episodes: true
  episode_seconds: 10.0
  fitness: pace               # travel up to 1.4 m/s x time alive, + 1 per second alive (at most 24)
  alive_weight: 1.0
  gait_weight: 0.15           # as configs/reflex_3d_gait_fixed.yaml
  gait_per_second: true       # x 10 s: about 9 of the 24 at 6.2 SD^2, fallen or not
train:
  seed: 10
  checkpoint_every_chunks: 5
  keep_checkpoints: 2

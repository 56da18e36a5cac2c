# Issue 33, the two-stage route's first stage, second try: the shipped 3-D walker
# (benchmarks/results/walk3d, the 3d_yaw controller: 15 of 16 episodes walk 10 s; gait RMSE
# 2.85 / 1.05 / 2.76 / 1.50 SD on hip ad/abduction, hip flexion, knee and ankle) moved towards
# Schwartz 2008's curves by CMA-ES, as configs/reflex_3d_gait.yaml, but on the same 16 starts every
# generation (es.fixed_episodes), the lever that took stage 3b to 15 of 16 (issue 31): the first
# try's new starts each generation left the candidates' gait differences under the noise of
# which starts fell (flat over 53 generations, benchmarks/HISTORY.md section 24). The starts at
# 0.03 rad (stage 3b's) so that what is found keeps walking at the evaluation's 0.02.
#   atsd3 train --cpu-devices 2 --config configs/reflex_3d_gait_fixed.yaml --run-dir runs/reflex_3d_gait_fixed
#   atsd3 train --cpu-devices 2 --resume runs/reflex_3d_gait_fixed          # continue after a stop
#   atsd3 evaluate runs/reflex_3d_gait_fixed --episodes 16
# Measured (2026-12-25, 76 generations, 62.3 min): the population's gait RMSE over the alive steps
# 2.85 -> 2.48 SD; its best (benchmarks/results/reflex/walk3d_gait) walks 13 of 16 at 0.02 rad, RMSE
# 2.53 / 0.80 / 2.37 / 1.34 SD (0.89x / 0.76x / 0.86x / 0.89x walk3d's; benchmarks/HISTORY.md section 30).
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
  init_params: benchmarks/results/walk3d/params_best.txt
  optimise: all
  population: 16
  sigma: 0.02
  generations: 150
  episodes: 16
  fixed_episodes: true
  episode_seconds: 10.0
  fitness: pace               # travel up to 1.4 m/s x time alive, + 1 per second alive (at most 24)
  alive_weight: 1.0
  gait_weight: 0.15           # as configs/reflex_3d_gait.yaml: about 11 of the 24 at walk3d's 7.6 SD^2
train:
  seed: 9
  checkpoint_every_chunks: 5
  keep_checkpoints: 2

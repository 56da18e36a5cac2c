# Issue 33, how close the 3-D reflex gait can come to Schwartz 2008's at all: CMA-ES as
# configs/reflex_3d_gait_per_second.yaml (all 56 parameters of the 3d_yaw controller, 16 fixed starts
# at 0.03 rad, the gait charged per second alive), from the gait search's best
# (benchmarks/results/reflex/walk3d_gait: 13 of 16 walk 10 s, 0.76-0.89x walk3d's RMSE), with the
# gait four times as heavy (es.gait_weight 0.6): x 10 s, about 37 of fitness at its 6.2 SD^2 against
# the 24 that walking 10 s at 1.4 m/s earns, so halving every joint's RMSE (to 1.5 SD^2) is worth
# more than walking. A diagnosis, not a walker: where this search's gait ends is the nearest the
# reflex base reaches, with walking traded for it; the two-stage route's AT_SD3 stage and the
# searches at 0.15 took no joint below 0.74x walk3d's RMSE. New fixed starts (seed 11).
#   atsd3 train --cpu-devices 2 --config configs/reflex_3d_gait_heavy.yaml --run-dir runs/reflex_3d_gait_heavy
#   atsd3 train --cpu-devices 2 --resume runs/reflex_3d_gait_heavy        # continue after a stop
#   atsd3 evaluate runs/reflex_3d_gait_heavy --episodes 16
# Measured (2026-12-25, 52 generations, 43.9 min, stopped, resumable): the population's gait RMSE
# 2.77 -> 2.61 SD while its full episodes went 52 -> 71-78 %; its best walks 14 of 16 at 0.02 rad, RMSE
# 2.63 / 0.88 / 2.31 / 1.44 SD (0.92x / 0.84x / 0.84x / 0.96x walk3d's; benchmarks/HISTORY.md section 32).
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
  init_params: benchmarks/results/reflex/walk3d_gait/params_best.txt
  optimise: all
  population: 16
  sigma: 0.02
  generations: 150
  episodes: 16
  fixed_episodes: true
  episode_seconds: 10.0
  fitness: pace               # travel up to 1.4 m/s x time alive, + 1 per second alive (at most 24)
  alive_weight: 1.0
  gait_weight: 0.6            # x 10 s: about 37 at 6.2 SD^2, fallen or not
  gait_per_second: true
train:
  seed: 11
  checkpoint_every_chunks: 5
  keep_checkpoints: 2

# CMA-ES for a robust planar reflex walker: params_2D walks configs/reflex_planar.yaml's 10 s, but
# white noise of std 0.005 on its excitations, or a constant 0.02 on one muscle, topples it within
# a few seconds (benchmarks/reflex_sensitivity.py), so no residual policy can explore on top of it.
# This searches from params_2D for a set that walks with 0.01 of excitation noise and the gait
# adjustment preset's reset noise (0.02 rad), fitness = distance + 1 m per second alive. Half of
# each candidate's episodes run without the noise: a first run with noise in every episode found a
# set that walks under noise but falls without it (benchmarks/HISTORY.md section 9).
#   atsd3 train --config configs/reflex_planar_robust.yaml --run-dir runs/reflex_planar_robust
env_name: l2m2019
env:
  model: planar
  difficulty: 0
  gait_reward: false
  init_qpos_noise: 0.02
  init_pose: [1.7, 0.0, 0.9023245653983966, 0.20123038812855829,
              0.0, -0.6952390849304798, -0.3231075259785814, 0.1709011708233401,
              0.0, -0.05282323914341899, -0.8041966456860847, -0.17453292519943295]
agent:
  algorithm: cmaes
es:
  controller: 2d
  init_params: params_2D
  population: 16
  sigma: 0.05
  generations: 150
  episodes: 4
  episode_seconds: 10.0
  fitness: distance
  alive_weight: 1.0
  excitation_noise: 0.01
  noise_free_episodes: 2
train:
  seed: 0
  checkpoint_every_chunks: 10

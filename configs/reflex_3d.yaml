# CMA-ES (evosax) over the 46 parameters of osim-rl's 3-D reflex controller on the 3-D leg.
# Start: params_3D_init (params_2D plus nine 1.0), from osim-rl's example pose at difficulty 0,
# with init_qpos_noise 0.02 so the gait must be robust to the start. Fitness: L2M2019's episode
# return (R_b: alive, footsteps, velocity error against 1.4 m/s, effort) over 10 s, the mean of
# 2 episodes per candidate. The controller's two quirks are fixed (fix_quirks): with them, the
# same search reached a third lower survival in 40 generations. benchmarks/HISTORY.md section 8
# gives the measured run (this preset, stopped before es.generations).
#   atsd3 train --config configs/reflex_3d.yaml --run-dir runs/reflex_3d
#   atsd3 train --resume runs/reflex_3d                         # continue after a stop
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
  controller: 3d
  fix_quirks: true
  init_params: params_3D_init
  optimise: all
  generations: 2000
  population: 32
  sigma: 0.1
  episodes: 2
  episode_seconds: 10.0
  fitness: return
train:
  seed: 0
  checkpoint_every_chunks: 10
  keep_checkpoints: 2

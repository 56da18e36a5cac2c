# osim-rl's reflex controller (Song & Geyer 2015) on the planar leg, as osim-rl's
# examples/sim_L2M2019_controller1.py runs it in OpenSim: params_2D, that example's initial pose
# with rightward speed 0, difficulty 0 (OpenSim 4.6: walks 10 s, 14.06 m).
#   atsd3 train --config configs/reflex_planar.yaml             # records params_2D as the run's policy
#   atsd3 train --config configs/reflex_planar.yaml es.generations=50   # CMA-ES from params_2D
#   atsd3 evaluate RUN_DIR; atsd3 report RUN_DIR; atsd3 render RUN_DIR --out walk.mp4
env_name: l2m2019
env:
  model: planar
  difficulty: 0
  gait_reward: false          # L2M2019's reward R_b only, as osim-rl's CMA-ES scripts
  init_pose: [1.7, 0.0, 0.9023245653983966, 0.20123038812855829,
              0.0, -0.6952390849304798, -0.3231075259785814, 0.1709011708233401,
              0.0, -0.05282323914341899, -0.8041966456860847, -0.17453292519943295]
agent:
  algorithm: cmaes
es:
  controller: 2d
  init_params: params_2D
  generations: 0
  population: 16
  sigma: 0.02
  episodes: 1
  episode_seconds: 10.0
  fitness: return
train:
  seed: 0
  checkpoint_every_chunks: 10

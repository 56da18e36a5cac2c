# CMA-ES over the 3-D steering walker with training wheels and a curriculum that takes them off
# (issue 31's 3-D walker, route "more CMA-ES"; benchmarks/HISTORY.md section 16). The wheels are a
# virtual torque on the pelvis list and yaw (env.assist_stiffness / assist_damping, Yu, Turk and Liu
# 2018's virtual assistant); es.assist_decay lowers their scale by 0.7 each time 40 % of the
# population's episodes walk the whole 10 s, and to 0 below 0.1. The run's policy is the best
# candidate at the last scale, and it is evaluated without the wheels. The search starts from the
# steering search's best (benchmarks/results/reflex/r3d_steer2) and walks at the target pace
# (es.fitness: pace, 1.4 m/s).
#   atsd3 train --cpu-devices 2 --config configs/reflex_3d_wheels.yaml --run-dir runs/r3d_wheels
#   atsd3 train --cpu-devices 2 --resume runs/r3d_wheels es.generations=1200   # continue after a stop
#   atsd3 evaluate runs/r3d_wheels --episodes 16                               # without the wheels
env_name: l2m2019
env:
  model: 3d
  difficulty: 0
  gait_reward: false
  init_qpos_noise: 0.02
  init_pose: [1.7, 0.0, 0.9023245653983966, 0.20123038812855829,
              0.0, -0.6952390849304798, -0.3231075259785814, 0.1709011708233401,
              0.0, -0.05282323914341899, -0.8041966456860847, -0.17453292519943295]
  assist_stiffness: [0.0, 500.0, 500.0]   # N m/rad on the pelvis tilt (none), list and yaw
  assist_damping: [0.0, 100.0, 100.0]     # N m s/rad
agent:
  algorithm: cmaes
es:
  controller: 3d_steer
  fix_quirks: true
  init_params: benchmarks/results/reflex/r3d_steer2/params_best.txt
  optimise: all
  generations: 900
  population: 16
  sigma: 0.05
  episodes: 4
  episode_seconds: 10.0
  fitness: pace
  assist_decay: 0.7
  assist_advance_at: 0.4
  assist_floor: 0.1
train:
  seed: 0
  checkpoint_every_chunks: 10
  keep_checkpoints: 2

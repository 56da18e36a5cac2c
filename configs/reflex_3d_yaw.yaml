# Issue 31: the 3-D steering walker with a yaw torque of its own. The wheels curriculum's walker
# (benchmarks/results/reflex/r3d_wheels2: 2 of 16 walk without wheels) walks 8 of 16 with light
# yaw wheels alone (k 20 N m/rad, b 4 N m s/rad on the pelvis yaw; 1 of 16 with the same on the
# list), so what it lacks is a small yaw torque. The model has no hip rotation, but its hip adduction
# axis turns with hip flexion, so the ab/adductors of a flexed hip can give one: the 3d_yaw
# controller (atsd3_jax.agents.reflex) asks them for k_P e - k_D w (heading error e, yaw rate w),
# stance and swing gains apart. CMA-ES moves the ten extension parameters (steering and yaw torque)
# from that walker, without wheels; 8 episodes a candidate.
#   atsd3 train --cpu-devices 2 --config configs/reflex_3d_yaw.yaml --run-dir runs/r3d_yaw
#   atsd3 train --cpu-devices 2 --resume runs/r3d_yaw          # continue after a stop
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
  controller: 3d_yaw
  fix_quirks: true
  init_params: benchmarks/results/reflex/r3d_wheels2/params_best.txt
  optimise: steering
  generations: 120
  population: 16
  sigma: 0.3
  episodes: 8
  episode_seconds: 10.0
  fitness: pace
train:
  seed: 0
  checkpoint_every_chunks: 10
  keep_checkpoints: 2

# Issue 31, stage 3: the 3-D walker (benchmarks/results/walk3d, the 3d_yaw controller, generation
# 80's mean of stage 2: 14 of 16 episodes walk 10 s, 53 of 64; 5 of 8 in OpenSim) searched further
# for robustness. All 56 parameters from it, small steps, and twice stage 2's episodes a candidate
# (16: with about 80 % of episodes walking, 8 tell candidates apart by little); half of them under a
# little white noise on the excitations, for a walker that does not need the exact sim it was found in.
#   atsd3 train --cpu-devices 2 --config configs/reflex_3d_yaw_robust.yaml --run-dir runs/r3d_yaw3
#   atsd3 train --cpu-devices 2 --resume runs/r3d_yaw3          # continue after a stop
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
  init_params: benchmarks/results/walk3d/init_params.txt
  optimise: all
  generations: 150
  population: 16
  sigma: 0.02
  episodes: 16
  noise_free_episodes: 8
  excitation_noise: 0.005
  episode_seconds: 10.0
  fitness: pace
train:
  seed: 3
  checkpoint_every_chunks: 5
  keep_checkpoints: 2

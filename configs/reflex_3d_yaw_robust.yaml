# Issue 31, stage 3: the stage-2 3-D walker (benchmarks/results/reflex/walk3d_stage2, the 3d_yaw
# controller, generation 80's mean of stage 2: 14 of 16 episodes walk 10 s, 53 of 64; 5 of 8 in OpenSim) searched further
# for robustness. All 56 parameters from it, small steps, and twice stage 2's episodes a candidate
# (16: with about 80 % of episodes walking, 8 tell candidates apart by little); half of them under a
# little white noise on the excitations, for a walker that does not need the exact sim it was found in.
#   atsd3 train --cpu-devices 2 --config configs/reflex_3d_yaw_robust.yaml --run-dir runs/r3d_yaw3
#   atsd3 train --cpu-devices 2 --resume runs/r3d_yaw3          # continue after a stop
# Measured (benchmarks/HISTORY.md section 19): flat over 14 generations (the population's full
# episodes 0.73-0.89, as generation 1's), stopped. The same with the muscles 1.2x slower and no
# noise (benchmarks/results/reflex/r3d_yaw4: env.patient.activation_time_scale=[all=1.2]
# es.excitation_noise=0 es.noise_free_episodes=0 es.sigma=0.03 train.seed=4, 48 generations, 55.8
# min) found a walker that keeps walking with slow muscles (26 of 32 at 1.25x, the start 17 of 32)
# and as often here (56 of 64), but walks 0 of 8 in OpenSim (the start: 5 of 8).
# At a 0.5 ms physics step with the time constants drawn per episode in [0.9, 1.1] (runs/r3d_yaw5:
# env.sim_dt=0.0005 "env.random_activation_time_scale=[0.9,1.1]" es.excitation_noise=0
# es.noise_free_episodes=0 train.seed=5; 20 generations, 48.0 min, 2026-12-23): flat as well, the
# population's full episodes 0.75-0.96 with no trend (0.89 at generation 1); stopped.
# Under more start noise, where walk3d walks only 15 of 32 (benchmarks/results/reflex/r3d_yaw6:
# env.init_qpos_noise=0.05 es.excitation_noise=0 es.noise_free_episodes=0 train.seed=6; 55
# generations, 110.1 min, 2026-12-24): generation 50's mean walks as walk3d does here (15 of 32 at
# 0.05, 28 of 32 at 0.02) and 6 of 8 in OpenSim (walk3d 5 of 8); stopped (HISTORY.md section 22).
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
  init_params: benchmarks/results/reflex/walk3d_stage2/params_best.txt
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

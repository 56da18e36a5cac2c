# Issue 33, the two-stage route's first stage: the stage-2 3-D walker (benchmarks/results/reflex/
# walk3d_stage2, the 3d_yaw controller, 14 of 16 episodes walk 10 s; gait RMSE 2.92 / 1.10 / 2.91 / 1.55 SD on hip
# ad/abduction, hip flexion, knee and ankle, Table 3) moved towards the normative gait by CMA-ES, as
# configs/reflex_planar_gait.yaml moved the planar walker (0.78x / 0.90x / 0.84x): the pace fitness
# minus es.gait_weight x the time integral of the squared distance from Schwartz 2008's curves in SDs
# (the env's metrics["gait_deviation"], the four joints weighted alike, hip ad/abduction live).
# walk3d's per-step deviation is about 7.6 SD^2 (its gait RMSE over the alive steps 2.75 SD, measured
# at the search's first generations; the cycle table's 2.16 SD averages over cycles first), so at
# 0.15 its 10 s cost about 11 of the pace fitness' 24, as reflex_planar_gait's 13; at 0.25 (tried,
# 2 generations) they cost 19 and a second alive earns only 0.5 net, too little against a fall.
# 16 episodes a candidate (with about 85 % of episodes walking, falls are most of a candidate's
# fitness noise), all 56 parameters, small steps.
#   atsd3 train --cpu-devices 2 --config configs/reflex_3d_gait.yaml --run-dir runs/reflex_3d_gait
#   atsd3 train --cpu-devices 2 --resume runs/reflex_3d_gait          # continue after a stop
#   atsd3 evaluate runs/reflex_3d_gait --episodes 16
env_name: l2m2019
env:
  model: 3d
  difficulty: 0               # a constant 1.4 m/s target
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
  population: 16
  sigma: 0.02
  generations: 150
  episodes: 16
  episode_seconds: 10.0
  fitness: pace               # travel up to 1.4 m/s x time alive, + 1 per second alive (at most 24)
  alive_weight: 1.0
  gait_weight: 0.15           # 1.14 of the 2.4 per second alive walking earns at 7.6 SD^2: walking beats falling by 1.26/s
train:
  seed: 0
  checkpoint_every_chunks: 10
  keep_checkpoints: 2

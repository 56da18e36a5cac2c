# Issue 31: residual RL over the 3-D steering reflex walker with training wheels that the run takes
# off (Yu, Turk and Liu 2018's curriculum, here for the RL policy rather than for CMA-ES). AT_SD3
# as in configs/residual_3d.yaml (corrections in [-0.1, 0.1] to the excitations of the 3d_steer
# reflex controller), over the wheels curriculum's CMA-ES walker (benchmarks/results/reflex/
# r3d_wheels2: 2 of 16 walk without wheels, 4.90 s mean survival), with light wheels on the pelvis
# list and yaw: k 20 N m/rad, b 4 N m s/rad, 0.04 of stage A's (configs/reflex_3d_wheels.yaml). With
# them that walker walks 3 of 8 episodes, 7.42 s mean survival (0.014 of stage A's: 4 of 8, 7.43 s;
# 0.118: 3 of 8, 6.94 s); with stage A's whole wheels it falls in 1.6-3.1 s (`python
# benchmarks/yaw_diagnosis.py --params benchmarks/results/reflex/r3d_wheels2/params_best.txt
# --controller 3d_steer --episodes 8 "env.assist_damping=[0,4,4]" "env.assist_stiffness=[0,20,20]"`).
# Their scale falls linearly from 1, where the updates start, to 0 over
# train.assist_anneal_transitions; the in-training evaluations, keep_best and load_policy judge the
# policy without them.
#   atsd3 train --cpu-devices 2 --config configs/residual_3d_wheels.yaml --run-dir runs/residual_3d_wheels
#   atsd3 train --cpu-devices 2 --resume runs/residual_3d_wheels          # continue after a stop
env_name: l2m2019
env:
  model: 3d
  difficulty: 0
  init_pose: [1.7, 0.0, 0.9023245653983966, 0.20123038812855829,
              0.0, -0.6952390849304798, -0.3231075259785814, 0.1709011708233401,
              0.0, -0.05282323914341899, -0.8041966456860847, -0.17453292519943295]
  init_qpos_noise: 0.02
  gait_reward: false
  assist_stiffness: [0.0, 20.0, 20.0]
  assist_damping: [0.0, 4.0, 4.0]
agent:
  algorithm: sd3
  attention: true
  attention_pairs: 10
  autoencoder: true
  actor_layer_norm: true
  param_noise: true
  param_noise_sigma: 0.02
  base_controller: reflex
  base_params: benchmarks/results/reflex/r3d_wheels2/params_best.txt
  base_mode: 3d_steer
  base_fix_quirks: true       # as the steering search ran it (es.fix_quirks: true)
  residual_scale: 0.1
  residual_penalty: 0.4
  actor_warmup_updates: 5000
train:
  num_envs: 32
  steps_per_chunk: 50
  replay_ratio: 0.03125
  warmup_actions: policy
  total_env_steps: 4000000
  assist_anneal_transitions: 300000
  time_budget_s: 3600
  buffer_capacity: 1000000
  eval_every_chunks: 25
  keep_best: true
  checkpoint_every_chunks: 25
  keep_checkpoints: 2

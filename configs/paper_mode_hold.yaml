# Issue 32: paper mode (AT_SD3 in the 22 excitations, the planar leg) as it reached its peak, with
# the levers against losing it. The run is benchmarks/results/paper_mode/at_sd3_dagger_freeze's
# (configs/paper_mode_planar.yaml with DAgger labels from the reflex walker, agent.bc_labels reflex,
# the policy acting from 40,000 transitions, the observation statistics frozen there): it walked
# 13 of 16 at 51,200 transitions and fell in 16 of 16 12,800 later, while its updates were still
# cloning the labels (benchmarks/HISTORY.md section 9). Here every 4th chunk is evaluated (6,400
# transitions), train.keep_best keeps the best, and an evaluation 25 % below it rolls that learner
# back to it with its step sizes x 0.3 (train.rollback_step_factor): a learner that keeps losing
# its best moves ever more slowly from it. The target: the last three evaluations of the 3 h each
# >= 5 s mean survival.
#   atsd3 train --cpu-devices 2 --config configs/paper_mode_hold.yaml --run-dir runs/paper_mode_hold
#   atsd3 train --cpu-devices 2 --resume runs/paper_mode_hold          # continue after a stop
# Measured (2026-12-24/25, this 2-core machine alone, two sittings; benchmarks/results/paper_mode/hold,
# benchmarks/HISTORY.md sections 28-29): 964,800 transitions in its 3 h; last three evaluations
# 8.12 / 10.00 / 10.00 s (target met), 136 of 138 >= 5 s from the first rollback on, five rollbacks
# (the steps x 0.3^5 after the last, at 576,000 transitions).
env_name: l2m2019
env:
  model: planar
  difficulty: 0               # a constant 1.4 m/s target
  init_pose: [1.7, 0.0, 0.9023245653983966, 0.20123038812855829,
              0.0, -0.6952390849304798, -0.3231075259785814, 0.1709011708233401,
              0.0, -0.05282323914341899, -0.8041966456860847, -0.17453292519943295]
  init_qpos_noise: 0.02
  gait_reward: true
agent:
  algorithm: sd3
  attention: true
  attention_pairs: 10
  autoencoder: true
  ae_encoder_hidden: [256, 128]
  ae_latent_size: 64
  ae_decoder_hidden: [128, 256]
  ae_actor_gradient: true
  ae_learning_rate: 0.001
  actor_layer_norm: true
  critic_layer_norm: true
  actor_learning_rate: 0.001
  exploration_noise: 0.02     # of the half range: 0.01 in excitation units
  base_params: params_2D_pace # the reflex walker of the warm-up
  bc_warmup_updates: 20000    # cloning alone to 170,000 transitions
  attention_actor: false      # the actor reads the observation; the critics the attention's states
  ae_critic_gradient: false
  policy_noise: 0.02
  noise_clip: 0.05
  bc_weight: 100
  bc_labels: reflex           # DAgger: the reflex walker's excitations at every stored state
  freeze_obs_stats_after: 40000
train:
  num_envs: 32
  steps_per_chunk: 50
  replay_ratio: 0.125         # 4 updates per batched step
  warmup_transitions: 40000   # the reflex walker acts for the first 40,000 transitions
  warmup_actions: reflex
  warmup_noise: 0.01
  learning_starts: 10000      # 10,000 cloning updates inside the warm-up
  total_env_steps: 5000000    # the run ends at train.time_budget_s first
  time_budget_s: 10800        # the issue's 3 h budget on 2 CPU cores
  buffer_capacity: 1000000
  eval_every_chunks: 4
  eval_envs: 4
  checkpoint_every_chunks: 8
  keep_checkpoints: 4
  keep_best: true
  rollback_drop: 0.25
  rollback_step_factor: 0.3

# Paper mode (issue 14): AT_SD3 acting in the 22 excitations directly (no reflex controller under
# it), on the planar leg, with the reflex walker as a prior: its rollouts fill the replay buffer
# first (train.warmup_actions reflex, params_2D_pace with 0.01 of excitation noise), the actor
# clones them while they are collected (train.learning_starts inside the warm-up,
# agent.bc_warmup_updates), and TD3+BC's pull to the buffer's actions stays afterwards
# (agent.bc_weight). AT_SD3's parts as Table 2 except two sizes that cloning needs
# (benchmarks/reflex_cloning.py): the encoder is 256-128 to a latent of 64, not 256-128-64-32-16
# to 3, and the actor's loss trains it too. Exploration: Gaussian action noise of 0.01 (the pace walker walks under 0.01 of
# excitation noise; Table 2's parameter noise saturates the excitations).
# Measured (benchmarks/HISTORY.md section 9, "Paper mode"): the clone does not walk, because the attention's
# added states hide the state it needs, and the run falls within 1 s (32.8 min). Without attention
# and autoencoder (agent.attention=false agent.autoencoder=false) the clone walks, and the Q term
# undoes it once the policy acts.
#   atsd3 train --config configs/paper_mode_planar.yaml --run-dir runs/paper_mode_planar
#   atsd3 evaluate runs/paper_mode_planar --episodes 16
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
  bc_warmup_updates: 10000    # cloning alone while the warm-up's reflex data comes in
  bc_weight: 2.5              # then -Q / mean|Q| + 2.5 mean(((pi(s) - a) / 0.5)^2)
train:
  num_envs: 32
  steps_per_chunk: 50
  replay_ratio: 0.125         # 4 updates per batched step
  warmup_transitions: 90000   # the reflex walker acts for the first 90,000 transitions
  warmup_actions: reflex
  warmup_noise: 0.01
  learning_starts: 10000      # 10,000 cloning updates inside the warm-up
  total_env_steps: 5000000    # the run ends at train.time_budget_s first
  time_budget_s: 10800        # the issue's 3 h budget on 2 CPU cores
  buffer_capacity: 1000000
  eval_every_chunks: 10
  eval_envs: 4
  checkpoint_every_chunks: 25

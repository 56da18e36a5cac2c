# The default run: `atsd3 train` with no --config runs exactly this file (the code reads it:
# atsd3_jax.config.presets). Gait adjustment, the best set-up that fits the
# 35-minute budget on 2 CPU cores: Table 2's AT_SD3 (SD3 + key-value attention state reconstruction
# with 10 pairs + the autoencoder + parameter-space noise; batch 256, Adam 1e-4, hidden 256-128-64)
# as a residual over osim-rl's reflex walker on the planar leg. The reflex controller
# (params_2D_pace) walks by itself at 1.39 m/s, its gait the unadjusted one (the paper's Table 3);
# the policy adds corrections in [-0.1, 0.1] to its 22 excitations, starting at 0, and learns from
# R_b + R_g which corrections bring the joint angles towards the Schwartz 2008 curves (Table 4).
# This is Fig. 8's AT_SD3 on the walking leg (benchmarks/algorithm_comparison.py --setup
# gait_adjust) with one seed and the algorithm presets' train sizes. What it reaches: README.md,
# "the default run", and benchmarks/RESULTS.md.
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
  actor_layer_norm: true
  param_noise: true
  param_noise_sigma: 0.02     # not Table 2's 1.55: that saturates every correction and topples the walker
  base_controller: reflex
  base_params: params_2D_pace
  base_mode: 2d
  residual_scale: 0.1
  residual_penalty: 0.4       # the pull towards the reflex gait (TD3+BC's form)
  actor_warmup_updates: 1250  # the critics learn the reflex gait's values before the actor moves
train:
  num_envs: 32
  steps_per_chunk: 50
  replay_ratio: 0.03125       # updates per transition: 1 per batched step of the 32 envs
  warmup_actions: policy      # the warm-up explores the reflex gait, not uniform corrections
  total_env_steps: 500000
  buffer_capacity: 500000
  eval_every_chunks: 25
  keep_best: true             # also keep the best in-training evaluation's policy (--checkpoint best)

# Gait adjustment (issue 14) by modulating the reflex walker: AT_SD3 over params_2D_pace as in
# configs/gait_adjust_planar.yaml, but its actions offset the reflex controller's 37 parameters at
# every step (agent.residual_space: reflex_params, atsd3_jax.agents.residual.ReflexModulationWrapper; the
# supraspinal layer of Song & Geyer 2015 modulates the same reflexes) instead of adding to the 22
# excitations. The walker tolerates far more here: it walks 10 s under white noise of std 0.1 on
# every parameter at every step, and under a constant offset of +/-0.1 on any one parameter but
# one (benchmarks/reflex_sensitivity.py --space reflex_params), where noise of std 0.005 on the
# excitations topples params_2D. R_b + R_g as there; best/ keeps the most adjusted walking policy.
#   atsd3 train --config configs/gait_adjust_modulation.yaml --run-dir runs/gait_adjust_modulation
#   atsd3 evaluate runs/gait_adjust_modulation --checkpoint best --episodes 16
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
  param_noise_sigma: 0.02     # not Table 2's 1.55: that saturates every correction and topples the
                              # walker; sigma adapts from here (up or down) towards delta = 0.001
  param_noise_interval: 10    # adapt every 320 transitions
  critic_layer_norm: true
  base_controller: reflex
  base_params: params_2D_pace
  base_mode: 2d
  residual_space: reflex_params  # offsets to the 37 reflex parameters at each step, not excitations
  residual_scale: 0.2         # per parameter (in parameter units; params_2D_pace's lie in 0-3)
  residual_penalty: 0.4       # the pull towards the reflex gait (TD3+BC's form, its alpha = 2.5)
  actor_warmup_updates: 5000  # the critics learn the reflex gait's values before the actor moves
train:
  num_envs: 32
  steps_per_chunk: 50
  replay_ratio: 0.125         # 4 updates per batched step
  warmup_transitions: 10000
  warmup_actions: policy      # the warm-up explores the reflex gait, not uniform corrections
  total_env_steps: 2000000    # the run ends at train.time_budget_s first
  time_budget_s: 7200         # the issue's 2 h budget on 2 CPU cores
  buffer_capacity: 1000000
  eval_every_chunks: 25
  eval_envs: 4
  checkpoint_every_chunks: 25
  keep_best: true
  best_by: gait               # best/: the most evaluation episodes walking, then the lowest gait RMSE

# Learned ankle assistance for a patient with weak plantarflexors (issue 15): the planar leg with
# gastrocnemius and soleus at 40 % of their force (env.patient: weak_plantarflexors,
# envs/patient_config.py), walked by the reflex controller (params_2D_pace, the robust walker of
# configs/gait_adjust_planar.yaml) through the patient's muscles, with a bilateral ankle
# exoskeleton (peak 80 N m, 1000 N m/s, 2.0 kg per shank and 0.5 kg per foot). Each exo torque
# starts from 0.8 x the ankle moment the lost strength would add (env.exo.strength_assist_gain;
# alone it keeps 14 of 16 episodes walking 10 s, benchmarks/exo_assist_sweep.py). AT_SD3 commands
# the two exo torques on top (agent.base_controller: reflex with env.exo: atsd3_jax.agents.residual),
# starting at 0, and learns from R_b + R_g which assistance keeps the patient walking and brings
# the ankle towards the Schwartz 2008 curves.
#   atsd3 train --config configs/exo_weak_plantarflexors.yaml --run-dir runs/exo_weak_plantarflexors
#   atsd3 evaluate runs/exo_weak_plantarflexors --episodes 16
# The unassisted patient (the reflex walker alone, no exoskeleton):
#   atsd3 train --config configs/reflex_planar.yaml es.init_params=params_2D_pace env.patient=weak_plantarflexors env.init_qpos_noise=0.02 --run-dir runs/unassisted_weak_plantarflexors
#   atsd3 evaluate runs/unassisted_weak_plantarflexors --episodes 16
env_name: l2m2019
env:
  model: planar
  difficulty: 0               # a constant 1.4 m/s target
  init_pose: [1.7, 0.0, 0.9023245653983966, 0.20123038812855829,
              0.0, -0.6952390849304798, -0.3231075259785814, 0.1709011708233401,
              0.0, -0.05282323914341899, -0.8041966456860847, -0.17453292519943295]
  init_qpos_noise: 0.02
  gait_reward: true
  patient: weak_plantarflexors
  exo: ankle
  exo.strength_assist_gain: 0.8  # base torque: 0.8 x the moment the lost strength would add (envs.exoskeleton)
  w_exo_torque: 0.01          # a small price on torque: assistance only where it pays
agent:
  algorithm: sd3
  attention: true
  attention_pairs: 10
  autoencoder: true
  actor_layer_norm: true
  critic_layer_norm: true
  param_noise: true
  param_noise_sigma: 0.02     # sigma adapts from here towards delta = 0.001
  param_noise_interval: 10
  base_controller: reflex     # with env.exo: the reflex drives the muscles, the policy the exoskeleton
  base_params: params_2D_pace
  base_mode: 2d
  residual_penalty: 0.4       # the actor's pull towards the base assistance (TD3+BC's form; 0.1 fell more often, benchmarks/HISTORY.md section 10)
  actor_warmup_updates: 5000  # the critics learn the unassisted gait's values before the actor moves
train:
  num_envs: 32
  steps_per_chunk: 50
  replay_ratio: 0.125         # 4 updates per batched step
  warmup_transitions: 10000
  warmup_actions: policy      # the warm-up explores around no torque
  total_env_steps: 2000000    # the run ends at train.time_budget_s first
  time_budget_s: 7200         # the issue's 2 h budget on 2 CPU cores
  buffer_capacity: 1000000
  eval_every_chunks: 25
  eval_envs: 4
  checkpoint_every_chunks: 25

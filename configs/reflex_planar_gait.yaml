# The planar reflex walker moved towards the normative gait by CMA-ES (issue 14's gait-adjustment
# question: how far can the reflex controller's own parameters bring the joint curves towards
# Schwartz 2008's?): from params_2D_pace with its search's settings (pace fitness, 0.02 rad reset
# noise, half the episodes under 0.01 excitation noise), the fitness minus es.gait_weight x the time
# integral of the squared distance from the normative curves in SDs (the env's
# metrics["gait_deviation"]; hip flexion, knee and ankle: the planar leg's hip adduction is locked
# and weighted 0). At 0.25, params_2D_pace's 10 s (about 5 SD^2 per s) cost about 13 of the pace fitness' 24.
#   atsd3 train --config configs/reflex_planar_gait.yaml --run-dir runs/reflex_planar_gait
#   atsd3 evaluate runs/reflex_planar_gait --episodes 16
env_name: l2m2019
env:
  model: planar
  difficulty: 0               # a constant 1.4 m/s target
  gait_reward: false
  w_hip_adduction: 0.0        # locked on the planar leg: a constant in the deviation
  init_qpos_noise: 0.02
  init_pose: [1.7, 0.0, 0.9023245653983966, 0.20123038812855829,
              0.0, -0.6952390849304798, -0.3231075259785814, 0.1709011708233401,
              0.0, -0.05282323914341899, -0.8041966456860847, -0.17453292519943295]
agent:
  algorithm: cmaes
es:
  controller: 2d
  init_params: params_2D_pace
  population: 16
  sigma: 0.02
  generations: 60
  episodes: 4
  noise_free_episodes: 2
  excitation_noise: 0.01
  episode_seconds: 10.0
  fitness: pace               # travel up to 1.4 m/s x time alive, + 1 per second alive (at most 24)
  alive_weight: 1.0
  gait_weight: 0.25          # below the 2.4 per second alive walking earns at 5 SD^2: walking always beats falling
train:
  seed: 0
  checkpoint_every_chunks: 10

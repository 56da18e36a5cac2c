# The human adapting to a hip exoskeleton (issue 15's metabolic target), with CMA-ES standing for
# the wearer's motor adaptation: the healthy planar leg wears the bilateral hip exoskeleton, whose
# torque is 0.3 x the hip flexion moment of the wearer's own muscles (env.exo.moment_assist_gain:
# proportional myoelectric control, on the muscles' force), and CMA-ES re-tunes the reflex walker
# (from params_2D_pace, the search that found it: pace fitness, 0.02 rad reset noise, half the
# episodes under 0.01 excitation noise) with the metabolic proxy's time integral in the fitness
# (es.metabolic_weight). The unassisted arm is the same search without the device
# (env.exo=none): the saving the device gives is the assisted walker's metabolic proxy against that
# arm's, at the same speed, not against params_2D_pace, which was never asked to save effort.
#   atsd3 train --config configs/exo_hip_coadapt.yaml --run-dir runs/exo_hip_coadapt
#   atsd3 train --config configs/exo_hip_coadapt.yaml env.exo=none --run-dir runs/exo_hip_coadapt_unassisted
#   atsd3 evaluate runs/exo_hip_coadapt --episodes 16 (and the unassisted arm), then compare-gait
env_name: l2m2019
env:
  model: planar
  difficulty: 0               # a constant 1.4 m/s target
  gait_reward: false
  init_qpos_noise: 0.02
  init_pose: [1.7, 0.0, 0.9023245653983966, 0.20123038812855829,
              0.0, -0.6952390849304798, -0.3231075259785814, 0.1709011708233401,
              0.0, -0.05282323914341899, -0.8041966456860847, -0.17453292519943295]
  patient: healthy
  exo: hip
  exo.moment_assist_gain: 0.3  # exo torque = 0.3 x the muscles' own hip moment (the fixed walker: benchmarks/exo_assist_sweep.py --base moment)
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
  metabolic_weight: 10.0      # - 10 x the metabolic proxy's time integral (about 7.8 for params_2D_pace's 10 s)
train:
  seed: 0
  checkpoint_every_chunks: 10

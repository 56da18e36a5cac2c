# AT_SD3 with Table 2's replay buffer (5e6 transitions, 6.8 GiB in float16) and a run of 1,000,000
# transitions: at_sd3.yaml with only train.total_env_steps and
# train.buffer_capacity raised. The paper gives its run length as 12,000 episodes (Fig. 8), not in
# transitions; 1e6 is this project's choice (TrainConfig's default length; not measured here, about
# an hour on 2 CPU cores at at_sd3.yaml's speed). At 1e6 transitions the 5e6 buffer never
# evicts; it matters once the run is extended with
#   atsd3 train --resume RUN_DIR train.total_env_steps=...
env_name: l2m2019
agent:
  algorithm: sd3
  attention: true
  attention_pairs: 10
  autoencoder: true
  actor_layer_norm: true
  param_noise: true
train:
  num_envs: 32
  steps_per_chunk: 50
  replay_ratio: 0.03125  # updates per transition: 1 per batched step of the 32 envs
  total_env_steps: 1000000  # at_sd3.yaml: 500,000
  buffer_capacity: 5000000  # Table 2 (at_sd3.yaml: 500,000)
  eval_every_chunks: 25

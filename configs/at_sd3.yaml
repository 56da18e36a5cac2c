# AT_SD3: SD3 + key-value attention state reconstruction (n = 10 pairs, critic 1 scores, gradient
# stopped) + the autoencoder. Parameter-space noise joins when it is wired into the loop (issue 5).
env_name: l2m2019
agent:
  algorithm: sd3
  attention: true
  attention_pairs: 10
  autoencoder: true

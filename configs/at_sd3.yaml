# AT_SD3: SD3 + key-value attention state reconstruction (n = 10 pairs, critic 1 scores, gradient
# stopped) + the autoencoder + parameter-space noise (layer norm in the actor, sigma_0 1.55,
# delta 0.001, alpha 1.05: Table 2), which replaces the Gaussian action noise.
env_name: l2m2019
agent:
  algorithm: sd3
  attention: true
  attention_pairs: 10
  autoencoder: true
  actor_layer_norm: true
  param_noise: true

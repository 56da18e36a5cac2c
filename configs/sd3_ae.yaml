# SD3_AE (the paper's ablation): SD3 on the autoencoder's latent (Table 2: 256-128-64-32-16 -> 3 -> 16-32-64),
# no attention. The critic's gradient trains the encoder, the actor's does not (SAC-AE style).
env_name: l2m2019
agent:
  algorithm: sd3
  autoencoder: true

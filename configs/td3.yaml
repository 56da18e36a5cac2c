# TD3 (Fujimoto et al. 2018): clipped double Q, target smoothing, actor and targets every 2nd update.
env_name: l2m2019
agent:
  algorithm: td3

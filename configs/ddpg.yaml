# DDPG: one actor, one critic, no target smoothing.
env_name: l2m2019
agent:
  algorithm: ddpg

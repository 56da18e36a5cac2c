# SD3 (Pan et al. 2020) with Table 2 of Li et al. 2023: two actors, two critics, K = 50, beta = 0.05.
env_name: l2m2019
agent:
  algorithm: sd3

"""The SD3 family (DDPG, TD3, SD3, SD3_AE, AT_SD3)."""

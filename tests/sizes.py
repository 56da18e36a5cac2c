"""Test-size settings shared by the tests that train AT_SD3 on the leg (small nets and batches)."""

SMALL_AT_SD3 = {
    "agent.actor_hidden": [32, 32], "agent.critic_hidden": [32, 32], "agent.batch_size": 32,
    "agent.attention_pairs": 4, "agent.ae_encoder_hidden": [32, 16], "agent.ae_decoder_hidden": [32],
    "train.num_envs": 4, "train.replay_ratio": 0.25, "train.warmup_transitions": 80, "train.buffer_capacity": 1000,
}  # fmt: skip

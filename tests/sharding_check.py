"""Run by tests/test_train.py in a fresh process with 2 XLA host devices: a short pendulum run on one
device and sharded over two must agree. Prints the largest parameter difference and the returns."""

import os
import sys

os.environ["XLA_FLAGS"] = os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=2"
os.environ.setdefault("JAX_PLATFORMS", "cpu")

import jax
import numpy as np

from atsd3_jax.training.runtime import enable_compilation_cache

enable_compilation_cache()

from atsd3_jax.agents.sd3.train import train  # noqa: E402
from atsd3_jax.config import make_config  # noqa: E402

OVERRIDES = {
    "env_name": "pendulum", "agent.actor_hidden": [32, 32], "agent.critic_hidden": [32, 32], "agent.batch_size": 32,
    "agent.num_noise_samples": 8, "train.num_envs": 4, "train.steps_per_chunk": 25, "train.replay_ratio": 0.5,
    "train.warmup_transitions": 100, "train.buffer_capacity": 1000, "train.total_env_steps": 300, "train.eval_envs": 0,
    "train.num_seeds": 2,
}  # fmt: skip


def main() -> None:
    assert len(jax.devices()) == 2, jax.devices()
    runs = {}
    for devices in (1, 2):
        result = train(make_config({**OVERRIDES, "train.num_devices": devices}), progress=lambda r: None)
        shardings = {str(x.sharding) for x in jax.tree.leaves(result.state.buffer.data)}
        print(f"devices={devices} buffer sharding: {shardings}")
        runs[devices] = result
    a, b = (jax.tree.leaves(jax.device_get(runs[d].state.learner.actor_params)) for d in (1, 2))
    diff = max(float(np.max(np.abs(x - y))) for x, y in zip(a, b, strict=True))
    scale = max(float(np.max(np.abs(x))) for x in a)
    print(f"max_param_diff {diff:.3e} scale {scale:.3e}")
    print("returns", [r["reward_mean"] for r in runs[1].history], [r["reward_mean"] for r in runs[2].history])
    sys.exit(0)


if __name__ == "__main__":
    main()

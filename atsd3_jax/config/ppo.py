"""``ppo.*``: brax's PPO."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from atsd3_jax.config import Config


@dataclass(frozen=True)
class PPOConfig:
    """brax's PPO (``brax.training.agents.ppo``), used when ``agent.algorithm`` is ``ppo``. The env
    batch, run length, seed and evaluation come from ``train``; defaults follow MuJoCo Playground's
    locomotion settings, scaled to CPU batches."""

    learning_rate: float = 3e-4  # Adam
    entropy_cost: float = 1e-2  # entropy bonus weight
    discounting: float = 0.99  # gamma
    gae_lambda: float = 0.95  # GAE lambda
    clipping_epsilon: float = 0.2  # PPO ratio clip
    unroll_length: int = 20  # env steps per rollout segment
    batch_size: int = 64  # segments per minibatch
    num_minibatches: int = 8  # minibatches per rollout batch (batch_size * num_minibatches % num_envs == 0)
    num_updates_per_batch: int = 4  # SGD epochs over each rollout batch
    normalize_observations: bool = True  # running mean/std observation normalisation
    reward_scaling: float = 1.0  # rewards are multiplied by this
    max_grad_norm: float = 1.0  # global gradient clipping; 0 turns it off
    policy_hidden: tuple = (256, 128, 64)  # policy MLP widths
    value_hidden: tuple = (256, 128, 64)  # value MLP widths
    num_evals: int = 20  # evaluations (and metrics lines, checkpoints) over the run

    def checks(self, config: Config) -> list[tuple[str, bool, str]]:
        """(key, whether its value is possible, what it must be) for each key of this section, with
        the other sections as ``config`` has them; ``validate`` raises on the first impossible one."""
        t, p = config.train, config.ppo
        return [
            ("ppo.learning_rate", p.learning_rate > 0, "> 0"),
            ("ppo.entropy_cost", p.entropy_cost >= 0, ">= 0"),
            ("ppo.discounting", 0 <= p.discounting <= 1, "in [0, 1]"),
            ("ppo.gae_lambda", 0 <= p.gae_lambda <= 1, "in [0, 1]"),
            ("ppo.clipping_epsilon", p.clipping_epsilon > 0, "> 0"),
            ("ppo.unroll_length", p.unroll_length >= 1, ">= 1"),
            ("ppo.num_minibatches", p.num_minibatches >= 1, ">= 1"),
            ("ppo.batch_size", p.batch_size >= 1 and (p.batch_size * p.num_minibatches) % t.num_envs == 0,
             f">= 1, with ppo.batch_size * ppo.num_minibatches a multiple of train.num_envs ({t.num_envs})"),
            ("ppo.num_updates_per_batch", p.num_updates_per_batch >= 1, ">= 1"),
            ("ppo.reward_scaling", p.reward_scaling > 0, "> 0"),
            ("ppo.max_grad_norm", p.max_grad_norm >= 0, ">= 0 (0: no clipping)"),
            ("ppo.policy_hidden", len(p.policy_hidden) >= 1 and min(p.policy_hidden) >= 1, "positive widths"),
            ("ppo.value_hidden", len(p.value_hidden) >= 1 and min(p.value_hidden) >= 1, "positive widths"),
            ("ppo.num_evals", p.num_evals >= 1, ">= 1"),
        ]  # fmt: skip

"""``train.*``: the training loop (batched envs, replay, chunks, evaluation, checkpoints, seeds,
devices), shared by every algorithm where it applies."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from atsd3_jax.config.agent import OFF_POLICY
from envs.patient_config import exo_enabled

if TYPE_CHECKING:
    from atsd3_jax.config import Config

WARMUP_ACTIONS = ("uniform", "policy", "reflex")  # train.warmup_actions
BEST_BY = ("return", "gait")  # train.best_by


@dataclass(frozen=True)
class TrainConfig:
    """The training loop: batched envs, replay, chunks, evaluation, checkpoints, seeds and devices."""

    num_envs: int = 16  # batched envs stepping together
    total_env_steps: int = 1_000_000  # transitions per seed (the run length; raise it on --resume to extend)
    steps_per_chunk: int = 100  # batched env steps per compiled chunk
    # gradient updates per transition (the replay ratio; Algorithm 1: 1.0). Per batched step of
    # num_envs transitions that is replay_ratio * num_envs updates, which must be a whole number or
    # the reciprocal of one (one update every 1 / (replay_ratio * num_envs) batched steps)
    replay_ratio: float = 1.0
    warmup_transitions: int = 10_000  # no updates until this many transitions (warmup_actions act meanwhile)
    # what acts in the warm-up: "uniform" random actions, "policy": the initial policy with its
    # exploration noise (for a residual policy: the reflex gait, explored), or "reflex": the reflex
    # walker of agent.base_* (prior data in the buffer; with agent.base_controller none)
    warmup_actions: str = "uniform"
    warmup_noise: float = 0.01  # std of white noise on the reflex walker's excitations (warmup_actions reflex)
    # updates start after this many transitions; -1: at the end of the warm-up. Earlier than
    # warmup_transitions, the learner trains on the warm-up's data while it is collected (with
    # warmup_actions reflex and agent.bc_warmup_updates: cloning on the reflex walker's data alone)
    learning_starts: int = -1
    buffer_capacity: int = 5_000_000  # replay transitions per seed
    buffer_obs_dtype: str = "float16"  # "float16" or "float32"
    num_seeds: int = 1  # independent runs vmapped in one process
    seed: int = 0  # base PRNG seed (seed s of a multi-seed run folds in s)
    eval_every_chunks: int = 10  # 0: only at the end
    eval_envs: int = 4  # deterministic evaluation episodes (one per env)
    eval_max_steps: int = 0  # 0: the env's episode limit
    num_devices: int = 0  # shard the env batch and the replay buffer over this many local devices; 0: all
    watchdog_s: float = 1800.0  # abort (exit 124, stacks dumped) if a chunk takes longer
    # end the run (evaluated, checkpointed) after the chunk that passes this much training wall
    # time, resumes included (raise it on --resume to go on); 0: no limit
    time_budget_s: float = 0.0
    checkpoint_every_chunks: int = 50  # orbax checkpoint every this many chunks (and at the end); 0: end only
    keep_checkpoints: int = 2  # the last this many checkpoints are kept
    checkpoint_buffer: bool = True  # include the replay buffer (exact resume; its size is printed at start)
    # also keep, per seed, the policy of the highest in-training evaluation return so far in
    # <run>/best (``atsd3 evaluate RUN --checkpoint best``; off-policy learners)
    keep_best: bool = False
    # what "best" means: return (the highest evaluation return), or gait (the most evaluation
    # episodes that ran the whole evaluation, then the lowest RMSE from the normative joint curves
    # in SDs: the most adjusted gait among the ones that walk, which the bounded R_g's return does not rank)
    best_by: str = "return"
    # with keep_best: an evaluation whose return falls below its seed's best so far by more than
    # this fraction of it restores that seed's learner (networks, autoencoder, observation
    # statistics, optimisers) to the best evaluation's; the envs and the replay buffer go on. Early
    # stopping that keeps training from the best (issue 32's lever); 0: off
    rollback_drop: float = 0.0
    # with rollback_drop: each rollback also multiplies that seed's step sizes (actor, critics,
    # autoencoder; on top of any decay) by this factor, so a seed that keeps losing its best learns
    # ever more slowly from it (ReduceLROnPlateau's rule, on the evaluation); 1: the steps stay
    rollback_step_factor: float = 1.0
    tensorboard: bool = False  # also write TensorBoard event files (tensorboardX) to <run>/tensorboard
    # with the env's training wheels (env.assist_stiffness / assist_damping; off-policy learners): the
    # transitions per seed over which their scale falls linearly from 1, where the updates start, to
    # 0 (a curriculum, as Yu, Turk and Liu 2018's); 0: the wheels at their full gains throughout.
    # In-training evaluations run without them, as load_policy's policy does
    assist_anneal_transitions: int = 0

    @property
    def transitions_per_chunk(self) -> int:
        return self.num_envs * self.steps_per_chunk

    @property
    def update_schedule(self) -> tuple[int, int]:
        """(updates, every): ``updates`` learner updates every ``every`` batched env steps."""
        per_step = self.replay_ratio * self.num_envs
        if per_step >= 1:
            return round(per_step), 1
        return (1, round(1 / per_step)) if per_step > 0 else (0, 1)

    def replay_ratio_is_schedulable(self) -> bool:
        """replay_ratio * num_envs is a whole number or the reciprocal of one (or 0)."""
        per_step = self.replay_ratio * self.num_envs
        if per_step == 0:
            return True
        value = per_step if per_step >= 1 else 1 / per_step
        return abs(value - round(value)) < 1e-6

    def checks(self, config: Config) -> list[tuple[str, bool, str]]:
        """(key, whether its value is possible, what it must be) for each key of this section, with
        the other sections as ``config`` has them; ``validate`` raises on the first impossible one."""
        a, t = config.agent, config.train
        return [
            ("train.num_envs", t.num_envs >= 1, ">= 1"),
            ("train.total_env_steps", t.total_env_steps >= 0, ">= 0"),
            ("train.steps_per_chunk", t.steps_per_chunk >= 1, ">= 1"),
            ("train.replay_ratio", t.replay_ratio >= 0 and t.replay_ratio_is_schedulable(),
             f">= 0, with replay_ratio * train.num_envs ({t.num_envs}) a whole number or 1 / a whole number"),
            ("train.warmup_transitions", t.warmup_transitions >= 0, ">= 0"),
            ("train.warmup_actions", t.warmup_actions in WARMUP_ACTIONS, f"one of {', '.join(WARMUP_ACTIONS)}"),
            ("train.warmup_actions", t.warmup_actions != "reflex" or (config.env_name == "l2m2019"
             and a.base_controller == "none" and a.action_repeat == 1),
             "'reflex' only on env_name l2m2019, with agent.base_controller none and agent.action_repeat 1 "
             "(the reflex walker's excitations are the actions)"),
            ("train.warmup_actions", t.warmup_actions != "reflex" or not exo_enabled(config.env),
             "not 'reflex' with an exoskeleton (env.exo): the reflex walker commands no exo torques"),
            ("train.warmup_noise", t.warmup_noise >= 0, ">= 0"),
            ("train.keep_best", not t.keep_best or (a.algorithm in OFF_POLICY and t.eval_envs >= 1),
             f"false unless agent.algorithm is one of {', '.join(OFF_POLICY)} and train.eval_envs >= 1 "
             "(the best policy is chosen by the in-training evaluation)"),
            ("train.best_by", t.best_by in BEST_BY, f"one of {', '.join(BEST_BY)}"),
            ("train.rollback_drop", 0 <= t.rollback_drop < 1 and (t.rollback_drop == 0 or t.keep_best),
             "in [0, 1), and 0 unless train.keep_best is true (the rollback restores the best's learner)"),
            ("train.rollback_step_factor", 0 < t.rollback_step_factor <= 1
             and (t.rollback_step_factor == 1 or t.rollback_drop > 0),
             "in (0, 1], and 1 unless train.rollback_drop is on"),
            ("train.learning_starts", t.learning_starts >= -1, ">= 0, or -1 (the end of the warm-up)"),
            ("train.buffer_capacity", t.buffer_capacity >= max(a.batch_size, t.num_envs),
             f">= agent.batch_size ({a.batch_size}) and >= train.num_envs ({t.num_envs})"),
            ("train.buffer_obs_dtype", t.buffer_obs_dtype in ("float16", "float32"), "'float16' or 'float32'"),
            ("train.num_seeds", t.num_seeds >= 1, ">= 1"),
            ("train.eval_every_chunks", t.eval_every_chunks >= 0, ">= 0"),
            ("train.eval_envs", t.eval_envs >= 0, ">= 0"),
            ("train.eval_max_steps", t.eval_max_steps >= 0, ">= 0"),
            ("train.num_devices", t.num_devices >= 0, ">= 0 (0: all local devices)"),
            ("train.watchdog_s", t.watchdog_s > 0, "> 0"),
            ("train.time_budget_s", t.time_budget_s >= 0, ">= 0 (0: no limit)"),
            ("train.checkpoint_every_chunks", t.checkpoint_every_chunks >= 0, ">= 0 (0: at the end only)"),
            ("train.keep_checkpoints", t.keep_checkpoints >= 1, ">= 1"),
            ("train.assist_anneal_transitions", t.assist_anneal_transitions == 0 or (
             t.assist_anneal_transitions > 0 and a.algorithm in OFF_POLICY and getattr(config.env, "assisted", False)),
             f"0, or > 0 with agent.algorithm one of {', '.join(OFF_POLICY)} and the env's training wheels on "
             "(env.assist_stiffness / env.assist_damping)"),
        ]  # fmt: skip

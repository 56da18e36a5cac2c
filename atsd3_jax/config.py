"""The trainer's configuration: frozen dataclasses with dotted overrides and validation.

``Config`` holds the env's own config (``envs.get_default_config(env_name)``), the learner's
``AgentConfig`` and the loop's ``TrainConfig``. ``make_config({"agent.batch_size": 64, ...})``
builds one; unknown keys, wrong types and impossible values fail here, before anything compiles,
with a message naming the key.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

import envs
from envs.config_utils import field_docs, replace_fields
from envs.patient_config import exo_enabled

ALGORITHMS = ("sd3", "td3", "ddpg", "ppo", "cmaes")
OFF_POLICY = ("sd3", "td3", "ddpg")


@dataclass(frozen=True)
class AgentConfig:
    """The SD3-family learner. Defaults: Table 2 of Li et al. 2023 (SD3 as Pan et al. 2020)."""

    # sd3: 2 actors, 2 critics; td3: 1 actor, clipped double Q; ddpg: 1 and 1; ppo: brax PPO;
    # cmaes: CMA-ES over the reflex controller's parameters (the es section)
    algorithm: str = "sd3"
    actor_hidden: tuple = (256, 128, 64)  # actor MLP widths
    critic_hidden: tuple = (256, 128, 64)  # critic MLP widths (on concat(obs, action))
    actor_learning_rate: float = 1e-4  # Adam
    critic_learning_rate: float = 1e-4  # Adam
    batch_size: int = 256  # minibatch per update (per SD3 half)
    gamma: float = 0.99  # discount
    n_step: int = 1  # n-step returns: targets sum up to n rewards of the same episode from the buffer
    tau: float = 0.005  # soft target-update rate
    # the three noise sizes below are in units of noise_scale: "range", fractions of the half action
    # range (high - low) / 2, as SD3's and TD3's code scale them by max_action (0.1 of [0, 1] is 0.05);
    # "absolute": action units
    noise_scale: str = "range"
    exploration_noise: float = 0.1  # std of the Gaussian action noise while training
    policy_noise: float = 0.2  # target smoothing noise std; DDPG uses none
    noise_clip: float = 0.5  # target smoothing noise is clipped to +/- this
    num_noise_samples: int = 50  # K: noisy next actions per next state (SD3; TD3 and DDPG use 1)
    softmax_beta: float = 0.05  # beta of SD3's softmax operator over the K target values
    importance_sampling: bool = False  # weight the K samples by 1 / density of their noise before the clip (SD3's code)
    policy_delay: int = 0  # actor and target updates every this many updates; 0: TD3 2, others 1
    actor_warmup_updates: int = 0  # the first this many updates train the critics only (the actor stays as it starts)
    actor_layer_norm: bool = False  # LayerNorm after each actor hidden layer (with param noise, Plappert et al.)
    critic_layer_norm: bool = False  # LayerNorm after each critic hidden layer
    action_repeat: int = 1  # frame skip: each action is held for this many env control steps (envs.wrappers)
    # AT_SD3's key-value attention reconstruction (Sec. 6.2): s'' = s + sum_j softmax(Q(s, u_j) / T)_j s_j
    attention: bool = False
    attention_pairs: int = 10  # n (s_j, u_j) pairs from the replay buffer (the paper's code: 10)
    attention_temperature: float = 1.0  # T of the attention softmax
    attention_shared_pairs: bool = True  # one set of pairs for a whole minibatch / env batch, else per state
    attention_critic: int = 0  # which critic scores (0: Q_1, as SPEC.md)
    # the actor acts on phi(s'') as the paper's (true), or on phi(s) (false: s'' only in the critics
    # and their targets, so that the added states do not disturb the actions; benchmarks/HISTORY.md section 9)
    attention_actor: bool = True
    # running mean / std of the observations (in the learner state, checkpointed): acting, learning,
    # the attention pairs and the autoencoder all see normalised observations
    normalize_observations: bool = True
    # the statistics stop updating after this many transitions (0: never), so that the actor's
    # input map stops moving once, e.g., a clone of the reflex walker's data starts acting
    freeze_obs_stats_after: int = 0
    observation_clip: float = 10.0  # normalised observations are clipped to +/- this; 0: no clip
    # the autoencoder (Table 2): features phi(s'') for actor and critic
    autoencoder: bool = False
    ae_encoder_hidden: tuple = (256, 128, 64, 32, 16)  # encoder widths (Table 2)
    ae_latent_size: int = 3  # latent (feature) size (Table 2)
    ae_decoder_hidden: tuple = (16, 32, 64)  # decoder widths, back to the observation
    ae_learning_rate: float = 1e-4  # Adam, its own optimizer
    ae_critic_gradient: bool = True  # SAC-AE style: the critic loss trains the encoder too
    ae_actor_gradient: bool = False  # ... the actor loss does not
    ae_paper_features: bool = False  # the paper code's reading: features = a 100-wide decoder output, no recon loss
    ae_paper_feature_size: int = 100  # width of that decoder output (with ae_paper_features)

    # gait adjustment (atsd3_jax.residual): "reflex" makes the policy's actions corrections in
    # [-residual_scale, residual_scale] added to osim-rl's reflex controller's excitations (clipped
    # to [0, 1]); "none": the policy's actions are the excitations (the paper). With an exoskeleton
    # (env.exo), "reflex" drives the muscles and the policy commands the exoskeleton alone, in [-1, 1]
    # x each torque's peak (residual_scale unused, residual_penalty pulls towards no torque)
    base_controller: str = "none"
    # the reflex controller of base_controller: reflex and of train.warmup_actions: reflex
    base_params: str = "params_2D"  # the reflex parameters: a shipped set (atsd3_jax/data) or a file
    base_mode: str = "2d"  # reflex controller mode: 2d (37 parameters), 3d (46) or 3d_steer (52)
    base_fix_quirks: bool = False  # the fixed versions of osim-rl's two controller quirks
    residual_scale: float = 0.2  # largest correction per excitation (per reflex parameter with reflex_params)
    # what the residual corrects under base_controller reflex: excitations (added to the reflex
    # controller's), or reflex_params (offsets to the reflex parameters at each step, in parameter
    # units: the policy modulates the reflex loops, which still make the excitations; no exoskeleton)
    residual_space: str = "excitations"
    # with an exoskeleton under the reflex controller: the policy's largest exo command, as a
    # fraction of each torque's peak (the commands add to env.exo.strength_assist_gain's base)
    exo_command_scale: float = 1.0
    # with an exoskeleton under the reflex controller: the policy also corrects the 22 reflex
    # excitations (x residual_scale) ahead of its exo commands, the human adapting to the device
    # (Luo et al. 2024 co-train both); the actions are then in [-1, 1], the exo part x exo_command_scale
    exo_human_residual: bool = False
    residual_zero_init: bool = True  # the actor's last layer starts at 0: the policy starts as the reflex gait
    # pull of the residual towards 0 (the reflex gait) in the actor loss, TD3+BC's form:
    # -Q / mean|Q| + residual_penalty * mean((a / residual_scale)^2); 0: the plain -Q
    residual_penalty: float = 0.0
    # behaviour cloning of the replay buffer's actions (with base_controller none; the buffer's first
    # transitions can be the reflex walker's: train.warmup_actions reflex). The first
    # bc_warmup_updates updates train the actor on mean(((pi(s) - a) / half range)^2) alone; after
    # them, bc_weight > 0 adds that term to -Q / mean|Q| (TD3+BC, Fujimoto & Gu 2021)
    bc_warmup_updates: int = 0
    bc_weight: float = 0.0  # TD3+BC's weight of the cloning term after bc_warmup_updates (0: none)
    # what the cloning term clones: "actions", the buffer's actions (once the policy acts, its own);
    # "reflex", the reflex walker's excitations at every stored state, the policy's included
    # (DAgger's expert labels, Ross et al. 2011; needs train.warmup_actions reflex, whose reflex
    # walker runs alongside the env; the buffer stores them: 22 floats more per transition)
    bc_labels: str = "actions"
    # parameter-space noise (Sec. 4.4, Plappert et al. 2017) instead of Gaussian action noise
    param_noise: bool = False
    param_noise_sigma: float = 1.55  # initial sigma (Table 2)
    param_noise_delta: float = 0.001  # desired action distance
    param_noise_alpha: float = 1.05  # adaptation coefficient
    param_noise_interval: int = 100  # env steps between adaptations (and fresh per-env perturbations)

    @property
    def variant(self) -> str:
        """The paper's name for this configuration (AT_SD3, SD3_AE, SD3, TD3, DDPG, PPO), with
        "+reflex" for a residual over the reflex controller."""
        if self.algorithm == "cmaes":
            return "REFLEX_CMAES"
        if self.algorithm == "sd3" and self.autoencoder:
            name = "AT_SD3" if self.attention else "SD3_AE"
        else:
            name = self.algorithm.upper() + ("+attention" if self.attention else "")
        return name + ("+reflex" if self.base_controller == "reflex" else "")

    @property
    def num_actors(self) -> int:
        return 2 if self.algorithm == "sd3" else 1

    @property
    def num_critics(self) -> int:
        return 1 if self.algorithm == "ddpg" else 2

    @property
    def target_samples(self) -> int:
        return self.num_noise_samples if self.algorithm == "sd3" else 1

    @property
    def target_noise(self) -> float:
        return 0.0 if self.algorithm == "ddpg" else self.policy_noise

    def noise_unit(self, low: float, high: float) -> float:
        """Action units per unit of the noise sizes (``noise_scale``)."""
        return 0.5 * (high - low) if self.noise_scale == "range" else 1.0

    @property
    def actor_delay(self) -> int:
        return self.policy_delay or (2 if self.algorithm == "td3" else 1)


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


ES_FITNESS = ("return", "distance", "pace")
PARAMS_DIR = Path(__file__).resolve().parent / "data"  # reflex parameter sets in osim-rl's format


def shipped_params_path(name_or_path: str | Path) -> Path:
    """The file of a reflex parameter set: ``atsd3_jax/data/<name>.txt`` for a shipped name, else the path."""
    shipped = PARAMS_DIR / f"{name_or_path}.txt"
    return shipped if shipped.is_file() else Path(name_or_path)


# parameters of each reflex controller mode (atsd3_jax.reflex)
REFLEX_PARAM_COUNT = {"2d": 37, "3d": 46, "3d_steer": 52}
BASE_CONTROLLERS = ("none", "reflex")  # agent.base_controller (atsd3_jax.residual)
WARMUP_ACTIONS = ("uniform", "policy", "reflex")  # train.warmup_actions
BC_LABELS = ("actions", "reflex")  # agent.bc_labels
BEST_BY = ("return", "gait")  # train.best_by
RESIDUAL_SPACES = ("excitations", "reflex_params")  # agent.residual_space


def _shipped_sets() -> str:
    return ", ".join(sorted(p.stem for p in PARAMS_DIR.glob("params_*.txt")))


def _reflex_params_fit(name_or_path: str, mode: str) -> bool:
    """The parameter file exists and holds the mode's count of values (or twice that: per leg)."""
    path = shipped_params_path(name_or_path)
    if not path.is_file():
        return False
    try:
        count = len([line for line in path.read_text().split() if line])
    except (OSError, UnicodeDecodeError):
        return False
    return count in (REFLEX_PARAM_COUNT[mode], 2 * REFLEX_PARAM_COUNT[mode])


@dataclass(frozen=True)
class ESConfig:
    """CMA-ES (evosax) over osim-rl's reflex controller (``atsd3_jax.es``), used when
    ``agent.algorithm`` is ``cmaes``. From ``train``: seed, num_devices, watchdog and checkpoints
    (``train.checkpoint_every_chunks`` counts generations)."""

    # reflex controller mode: 2d (37 parameters, hip ab/adduction fixed), 3d (46), or 3d_steer (52: 3d
    # plus heading-error and yaw-rate feedback into the placement targets, atsd3_jax.reflex)
    controller: str = "3d"
    fix_quirks: bool = False  # the fixed versions of osim-rl's two controller quirks (atsd3_jax.reflex)
    # start mean: a shipped set (params_2D, params_3D_init, ...) or a file; 37 values pad to 46 with 1.0,
    # and 46 to 3d_steer's 52 with 0.0 (no steering)
    init_params: str = "params_3D_init"
    # which parameters move: all, frontal (the 9 frontal-plane ones, and with 3d_steer the 6 steering
    # ones too), or steering (3d_steer's 6 alone); the rest stay at the start
    optimise: str = "all"
    # one parameter set per leg (right, then left; 2x the count), both starting from init_params (or
    # a file of 2x the count): an asymmetric controller, for a patient whose legs differ
    per_leg: bool = False
    population: int = 16  # candidates per generation
    sigma: float = 0.05  # initial CMA-ES step size, in parameter units
    generations: int = 100  # run length (raise it on --resume to continue); 0 records init_params as the policy
    episodes: int = 2  # episodes per candidate (reset keys shared by the candidates, new each generation)
    episode_seconds: float = 10.0  # rollout length of each episode (s)
    # return: the env's episode return; distance: forward travel + alive_weight per s alive; pace: as
    # distance, but travel beyond env.constant_target_speed x time alive counts against it
    fitness: str = "return"
    alive_weight: float = 1.0  # m of fitness per second alive (fitness distance and pace)
    effort_weight: float = 0.0  # minus this x time integral of the mean squared excitation (every fitness)
    # minus this x time integral of the env's metabolic proxy (volume-weighted activation squared,
    # env.w_metabolic's; every fitness): a walker that spends less muscle effort
    metabolic_weight: float = 0.0
    # minus this x time integral of the squared distance from the normative joint curves in SDs (the
    # env's metrics["gait_deviation"]; every fitness): a reflex gait closer to Schwartz 2008's
    gait_weight: float = 0.0
    # minus this x time integral of the squared pelvis yaw rate (rad²/s; every fitness): a 3-D walker
    # whose pelvis, which turns with the stance foot (no hip rotation), keeps still in yaw
    yaw_weight: float = 0.0
    excitation_noise: float = 0.0  # std of white noise on every excitation in the rollouts (robustness); 0: none
    noise_free_episodes: int = 0  # of each candidate's episodes, the first this many run without that noise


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
    tensorboard: bool = False  # also write TensorBoard event files (tensorboardX) to <run>/tensorboard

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


@dataclass(frozen=True)
class Config:
    env_name: str = "l2m2019"  # the env (envs.ALL_ENVS)
    env: Any = field(default_factory=lambda: envs.get_default_config("l2m2019"))  # the env's own config
    agent: AgentConfig = field(default_factory=AgentConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    es: ESConfig = field(default_factory=ESConfig)
    train: TrainConfig = field(default_factory=TrainConfig)


# osim-rl examples/sim_L2M2019_controller1.py's initial pose with rightward speed 0 (osim-rl 3.0.11
# init_pose order: forward and rightward speed, pelvis height, trunk lean, then per leg (right,
# left) hip adduct, hip flex, knee extend, ankle flex).
OSIM_RL_INIT_POSE = (
    1.7, 0.0, 0.9023245653983966, 0.20123038812855829,
    0.0, -0.6952390849304798, -0.3231075259785814, 0.1709011708233401,
    0.0, -0.05282323914341899, -0.8041966456860847, -0.17453292519943295,
)  # fmt: skip

# The train sizes of the paper-mode algorithm presets (configs/at_sd3.yaml and the other five of
# Fig. 8): 32 envs, one update per batched step, 500,000 transitions (about 30 minutes of AT_SD3 on
# 2 CPU cores on the 3-D leg). The default run uses them too, with the warm-up acting by the policy.
PRESET_TRAIN_SIZES: dict[str, Any] = {
    "train.num_envs": 32,
    "train.steps_per_chunk": 50,
    "train.replay_ratio": 1 / 32,  # one update per batched step (Algorithm 1's 1.0 is 32x the updates)
    "train.total_env_steps": 500_000,
    "train.buffer_capacity": 500_000,
    "train.eval_every_chunks": 25,
}

# AT_SD3 with Table 2's settings at the presets' sizes (configs/at_sd3.yaml; the default run until
# 2026-12-18): without --config, the overrides apply to this on any env other than the leg
AT_SD3_RUN: dict[str, Any] = {
    "agent.attention": True,
    "agent.autoencoder": True,
    "agent.actor_layer_norm": True,
    "agent.param_noise": True,
    **PRESET_TRAIN_SIZES,
}

# Gait adjustment on the leg: the planar leg's env, osim-rl's reflex walker under the residual, and
# the settings tuned for the residual (the set-up of configs/gait_adjust_planar.yaml at 1/32)
GAIT_ADJUSTMENT: dict[str, Any] = {
    "env.model": "planar",
    "env.difficulty": 0,  # a constant 1.4 m/s target
    "env.init_pose": list(OSIM_RL_INIT_POSE),
    "env.init_qpos_noise": 0.02,
    "env.gait_reward": True,
    "agent.param_noise_sigma": 0.02,  # Table 2's 1.55 saturates every correction and topples the walker
    "agent.base_controller": "reflex",
    "agent.base_params": "params_2D_pace",
    "agent.base_mode": "2d",
    "agent.residual_scale": 0.1,
    "agent.residual_penalty": 0.4,  # the pull towards the reflex gait (TD3+BC's form)
    "agent.actor_warmup_updates": 1250,  # the critics learn the reflex gait's values first (40,000 transitions)
    "train.warmup_actions": "policy",  # the warm-up explores the reflex gait, not uniform corrections
}

# What ``atsd3 train`` runs with no arguments, the best set-up that fits the 35 minutes on
# 2 CPU cores (benchmarks/RESULTS.md, "the default run"): gait adjustment. Table 2's AT_SD3
# (attention, autoencoder, parameter noise) acts as a residual in [-0.1, 0.1] over osim-rl's
# reflex walker (params_2D_pace) on the planar leg, and learns from R_b + R_g which corrections
# move the joint angles towards the normative curves; the set-up of Fig. 8 on the walking leg
# (benchmarks/algorithm_comparison.py --setup gait_adjust) with one seed. configs/default.yaml
# states the same run (tests/test_presets.py checks they agree).
# It keeps the best in-training evaluation's policy too (``atsd3 evaluate RUN --checkpoint best``):
# the residual can fall late in a run (RESULTS.md, "the default run").
DEFAULT_RUN: dict[str, Any] = {**AT_SD3_RUN, **GAIT_ADJUSTMENT, "train.keep_best": True}


def default_run(env_name: str = "l2m2019") -> dict[str, Any]:
    """What the overrides apply to without --config: ``DEFAULT_RUN`` on the leg, ``AT_SD3_RUN``
    (the default run without gait adjustment) on any other env."""
    return dict(DEFAULT_RUN if env_name == "l2m2019" else AT_SD3_RUN)


# Keys ``--resume`` accepts: run length, evaluation, checkpointing and logging. Everything else
# would change the trajectory the checkpoint belongs to.
RESUME_KEYS = (
    "train.total_env_steps", "train.eval_every_chunks", "train.eval_envs", "train.eval_max_steps",
    "train.watchdog_s", "train.time_budget_s", "train.checkpoint_every_chunks", "train.keep_checkpoints",
    "train.checkpoint_buffer", "train.keep_best", "train.tensorboard", "ppo.num_evals", "es.generations",
)  # fmt: skip


def make_config(overrides: dict[str, Any] | None = None, base: Config | None = None) -> Config:
    """``base`` (default ``Config()``) with dotted overrides applied, validated."""
    overrides = dict(overrides or {})
    config = base or Config()
    if isinstance(overrides.get("agent"), str):  # ``agent=ppo``: shorthand for agent.algorithm
        overrides["agent.algorithm"] = overrides.pop("agent")
    if "env_name" in overrides:
        name = overrides.pop("env_name")
        if name not in envs.ALL_ENVS:
            raise ValueError(f"config key 'env_name': unknown env {name!r}; available: {', '.join(envs.ALL_ENVS)}")
        if name != config.env_name:
            config = dataclasses.replace(config, env_name=name, env=envs.get_default_config(name))
    config = replace_fields(config, overrides)
    validate(config)
    return config


def flatten(mapping: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"agent": {"batch_size": 64}}`` -> ``{"agent.batch_size": 64}`` (the env's config stays nested)."""
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        if isinstance(value, dict):
            out.update(flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def load_config(path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> Config:
    """A YAML preset (nested sections ``env_name``, ``env``, ``agent``, ``train``; see ``configs/``)
    with dotted ``overrides`` on top, validated. No path: the defaults."""
    values: dict[str, Any] = {}
    if path is not None:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"config file {str(path)!r} not found")
        loaded = yaml.safe_load(path.read_text())
        if loaded is not None and not isinstance(loaded, dict):
            raise ValueError(f"config file {str(path)!r} must hold a mapping of sections, got {type(loaded).__name__}")
        values = flatten(loaded or {})
    return make_config({**values, **(overrides or {})})


def validate(config: Config) -> None:
    """Raise ValueError naming the first impossible value."""
    a, t, p, e = config.agent, config.train, config.ppo, config.es
    checks = [
        ("agent.algorithm", a.algorithm in ALGORITHMS, f"one of {', '.join(ALGORITHMS)}"),
        ("agent.actor_hidden", len(a.actor_hidden) >= 1 and min(a.actor_hidden) >= 1, "positive widths"),
        ("agent.critic_hidden", len(a.critic_hidden) >= 1 and min(a.critic_hidden) >= 1, "positive widths"),
        ("agent.actor_learning_rate", a.actor_learning_rate > 0, "> 0"),
        ("agent.critic_learning_rate", a.critic_learning_rate > 0, "> 0"),
        ("agent.batch_size", a.batch_size >= 1, ">= 1"),
        ("agent.gamma", 0 <= a.gamma <= 1, "in [0, 1]"),
        ("agent.n_step", a.n_step >= 1, ">= 1"),
        ("agent.tau", 0 < a.tau <= 1, "in (0, 1]"),
        ("agent.noise_scale", a.noise_scale in ("range", "absolute"), "'range' or 'absolute'"),
        ("agent.action_repeat", a.action_repeat >= 1, ">= 1"),
        ("agent.exploration_noise", a.exploration_noise >= 0, ">= 0"),
        ("agent.policy_noise", a.policy_noise >= 0, ">= 0"),
        ("agent.noise_clip", a.noise_clip >= 0, ">= 0"),
        ("agent.num_noise_samples", a.num_noise_samples >= 1, ">= 1"),
        ("agent.softmax_beta", a.softmax_beta >= 0, ">= 0 (inf gives the max)"),
        ("agent.policy_delay", a.policy_delay >= 0, ">= 0"),
        ("agent.actor_warmup_updates", a.actor_warmup_updates >= 0, ">= 0"),
        ("agent.attention_pairs", a.attention_pairs >= 1, ">= 1"),
        ("agent.attention_temperature", a.attention_temperature > 0, "> 0"),
        ("agent.attention_critic", 0 <= a.attention_critic < a.num_critics, f"a critic index below {a.num_critics}"),
        ("agent.attention_actor", a.attention_actor or a.attention, "true unless agent.attention is true"),
        ("agent.ae_encoder_hidden", len(a.ae_encoder_hidden) >= 1 and min(a.ae_encoder_hidden) >= 1, "positive widths"),
        ("agent.ae_decoder_hidden", min(a.ae_decoder_hidden, default=1) >= 1, "positive widths"),
        ("agent.ae_latent_size", a.ae_latent_size >= 1, ">= 1"),
        ("agent.ae_learning_rate", a.ae_learning_rate > 0, "> 0"),
        ("agent.ae_paper_feature_size", a.ae_paper_feature_size >= 1, ">= 1"),
        ("agent.observation_clip", a.observation_clip >= 0, ">= 0 (0: no clip)"),
        ("agent.freeze_obs_stats_after", a.freeze_obs_stats_after >= 0, ">= 0 (0: the statistics never freeze)"),
        ("agent.base_controller", a.base_controller in BASE_CONTROLLERS, f"one of {', '.join(BASE_CONTROLLERS)}"),
        ("agent.base_mode", a.base_mode in REFLEX_PARAM_COUNT, f"one of {', '.join(REFLEX_PARAM_COUNT)}"),
        ("agent.residual_scale", 0 < a.residual_scale <= 1, "in (0, 1]"),
        ("agent.residual_space", a.residual_space in RESIDUAL_SPACES, f"one of {', '.join(RESIDUAL_SPACES)}"),
        ("agent.residual_space", a.residual_space == "excitations" or (a.base_controller == "reflex"
         and not exo_enabled(config.env)), "excitations unless agent.base_controller is reflex with no env.exo"),
        ("agent.exo_command_scale", 0 < a.exo_command_scale <= 1, "in (0, 1]"),
        ("agent.residual_penalty", a.residual_penalty >= 0, ">= 0"),
        ("agent.base_params", (a.base_controller == "none" and t.warmup_actions != "reflex")
         or _reflex_params_fit(a.base_params, a.base_mode),
         f"a shipped parameter set ({_shipped_sets()}) or a file, with {a.base_mode}'s parameter count"),
        ("agent.base_controller", a.base_controller == "none" or a.algorithm != "cmaes",
         "'none' with agent.algorithm cmaes (the reflex controller is the policy there)"),
        ("agent.base_controller", a.base_controller == "none" or config.env_name == "l2m2019",
         "'none' unless env_name is l2m2019 (the reflex controller reads the leg's observation)"),
        ("agent.param_noise_sigma", a.param_noise_sigma > 0, "> 0"),
        ("agent.param_noise_delta", a.param_noise_delta > 0, "> 0"),
        ("agent.param_noise_alpha", a.param_noise_alpha > 1, "> 1"),
        ("agent.param_noise_interval", a.param_noise_interval >= 1, ">= 1"),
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
        ("agent.exo_human_residual", not a.exo_human_residual or (a.base_controller == "reflex"
         and exo_enabled(config.env)), "false unless agent.base_controller is reflex and env.exo has actuators"),
        ("train.warmup_noise", t.warmup_noise >= 0, ">= 0"),
        ("train.keep_best", not t.keep_best or (a.algorithm in OFF_POLICY and t.eval_envs >= 1),
         f"false unless agent.algorithm is one of {', '.join(OFF_POLICY)} and train.eval_envs >= 1 "
         "(the best policy is chosen by the in-training evaluation)"),
        ("train.best_by", t.best_by in BEST_BY, f"one of {', '.join(BEST_BY)}"),
        ("train.learning_starts", t.learning_starts >= -1, ">= 0, or -1 (the end of the warm-up)"),
        ("agent.bc_warmup_updates", a.bc_warmup_updates >= 0, ">= 0"),
        ("agent.bc_weight", a.bc_weight >= 0, ">= 0"),
        ("agent.bc_weight", (a.bc_weight == 0 and a.bc_warmup_updates == 0) or a.base_controller == "none",
         "0 with agent.base_controller reflex (a residual's pull to the reflex gait is agent.residual_penalty)"),
        ("agent.bc_labels", a.bc_labels in BC_LABELS, f"one of {', '.join(BC_LABELS)}"),
        ("agent.bc_labels", a.bc_labels != "reflex" or (t.warmup_actions == "reflex"
         and (a.bc_weight > 0 or a.bc_warmup_updates > 0)),
         "'actions' unless train.warmup_actions is reflex (the reflex walker that labels the states) and "
         "agent.bc_weight or agent.bc_warmup_updates is > 0 (a cloning term that uses them)"),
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
        ("es.controller", e.controller in REFLEX_PARAM_COUNT, f"one of {', '.join(REFLEX_PARAM_COUNT)}"),
        ("es.optimise", e.optimise in ("all", "frontal", "steering") and (e.optimise == "all" or e.controller
         in ("3d", "3d_steer")) and (e.optimise != "steering" or e.controller == "3d_steer"),
         "'all', 'frontal' (needs es.controller 3d or 3d_steer) or 'steering' (needs 3d_steer)"),
        ("es.population", e.population >= 2, ">= 2"),
        ("es.sigma", e.sigma > 0, "> 0"),
        ("es.generations", e.generations >= 0, ">= 0"),
        ("es.episodes", e.episodes >= 1, ">= 1"),
        ("es.episode_seconds", e.episode_seconds > 0, "> 0"),
        ("es.fitness", e.fitness in ES_FITNESS, f"one of {', '.join(ES_FITNESS)}"),
        ("es.alive_weight", math.isfinite(e.alive_weight), "finite"),
        ("es.effort_weight", e.effort_weight >= 0, ">= 0"),
        ("es.metabolic_weight", e.metabolic_weight >= 0, ">= 0"),
        ("es.gait_weight", e.gait_weight >= 0, ">= 0"),
        ("es.yaw_weight", e.yaw_weight >= 0, ">= 0"),
        ("es.excitation_noise", 0 <= e.excitation_noise <= 1, "in [0, 1]"),
        ("es.noise_free_episodes", 0 <= e.noise_free_episodes <= e.episodes, f"in [0, es.episodes ({e.episodes})]"),
        ("es.init_params", a.algorithm != "cmaes" or shipped_params_path(e.init_params).is_file(),
         f"a shipped parameter set ({_shipped_sets()}) or a file"),
        ("agent.algorithm", a.algorithm != "cmaes" or config.env_name == "l2m2019",
         "cmaes only with env_name l2m2019 (the reflex controller reads the leg's observation)"),
    ]  # fmt: skip
    for key, ok, allowed in checks:
        if not ok:
            value = lookup(config, key)
            raise ValueError(f"config key {key!r} must be {allowed}, got {value!r}")
    try:
        envs.validate_config(config.env_name, config.env)
    except (TypeError, ValueError) as error:
        raise type(error)(f"config key 'env': {error}") from None


def lookup(config: Config, key: str) -> Any:
    """The value at a dotted key."""
    value: Any = config
    for part in key.split("."):
        value = getattr(value, part)
    return value


def to_dict(config: Config) -> dict[str, Any]:
    """Nested plain values (tuples as lists), the form the run directory's config.yaml holds."""

    def plain(value):
        if dataclasses.is_dataclass(value):
            return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
        return list(value) if isinstance(value, tuple) else value

    return plain(config)


def from_dict(values: dict[str, Any]) -> Config:
    """Inverse of ``to_dict`` (validated, unknown keys refused; configs saved before the replay
    ratio existed are read as the runs they were, ``upgrade_saved``)."""
    return make_config(upgrade_saved(flatten(values)))


def upgrade_saved(flat: dict[str, Any]) -> dict[str, Any]:
    """A saved flat config in today's keys: ``train.updates_per_step`` u becomes
    ``train.replay_ratio`` u / num_envs, such a run had no observation normalisation and took its
    noise sizes in action units, and its ``agent.attention_stop_gradient`` (removed: the scores'
    gradient is always stopped) must be true. (Its env now has the bounded gait penalty.)"""
    if "train.updates_per_step" not in flat:
        return flat
    flat = dict(flat)
    per_step = flat.pop("train.updates_per_step")
    flat["train.replay_ratio"] = per_step / flat.get("train.num_envs", TrainConfig.num_envs)
    flat.setdefault("agent.normalize_observations", False)
    flat.setdefault("agent.noise_scale", "absolute")
    if flat.pop("agent.attention_stop_gradient", True) is not True:
        raise ValueError("config key 'agent.attention_stop_gradient': false is no longer supported")
    return flat


def differences(a: Config, b: Config) -> dict[str, tuple[Any, Any]]:
    """``{dotted key: (value in a, value in b)}`` for every field that differs."""
    fa, fb = flatten(to_dict(a)), flatten(to_dict(b))
    return {k: (fa.get(k), fb.get(k)) for k in sorted(set(fa) | set(fb)) if fa.get(k) != fb.get(k)}


def describe(config: Config | None = None) -> list[tuple[str, Any, str]]:
    """``(dotted key, value, meaning)`` for every field, from the dataclasses' own comments."""
    config = config or Config()
    rows: list[tuple[str, Any, str]] = []

    def walk(obj, prefix):
        docs = field_docs(type(obj))
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if dataclasses.is_dataclass(value):
                walk(value, f"{prefix}{f.name}.")
            else:
                rows.append((f"{prefix}{f.name}", value, docs.get(f.name, "")))

    walk(config, "")
    return rows

"""``agent.*``: the learner (the SD3 family's settings; ``agent.algorithm`` picks the algorithm),
the reflex base controller under a residual, and the shipped reflex parameter sets."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from envs.patient_config import exo_enabled

if TYPE_CHECKING:
    from atsd3_jax.config import Config

ALGORITHMS = ("sd3", "td3", "ddpg", "ppo", "cmaes")
OFF_POLICY = ("sd3", "td3", "ddpg")
PARAMS_DIR = Path(__file__).resolve().parent.parent / "data"  # reflex parameter sets in osim-rl's format


def shipped_params_path(name_or_path: str | Path) -> Path:
    """The file of a reflex parameter set: ``atsd3_jax/data/<name>.txt`` for a shipped name, else the path."""
    shipped = PARAMS_DIR / f"{name_or_path}.txt"
    return shipped if shipped.is_file() else Path(name_or_path)


# parameters of each reflex controller mode (atsd3_jax.agents.reflex)
REFLEX_PARAM_COUNT = {"2d": 37, "3d": 46, "3d_steer": 52, "3d_yaw": 56, "3d_phase": 111}
BASE_CONTROLLERS = ("none", "reflex")  # agent.base_controller (atsd3_jax.agents.residual)
BC_LABELS = ("actions", "reflex")  # agent.bc_labels
RESIDUAL_SPACES = ("excitations", "reflex_params")  # agent.residual_space
PARAM_NOISE_ADAPTATIONS = ("plappert", "proportional")  # agent.param_noise_adaptation


def shipped_sets() -> str:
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


def _reflex_param_names_fit(names: tuple, mode: str) -> bool:
    """``names`` are distinct parameter names of the reflex controller in ``mode`` (none is fine)."""
    if not names:
        return True
    from atsd3_jax.agents.reflex import PARAM_NAMES  # jax: only for a config that names parameters

    known = PARAM_NAMES[: REFLEX_PARAM_COUNT.get(mode, 0)]
    return len(set(names)) == len(names) and all(isinstance(n, str) and n in known for n in names)


@dataclass(frozen=True)
class AgentConfig:
    """The SD3-family learner. Defaults: Table 2 of Li et al. 2023 (SD3 as Pan et al. 2020)."""

    # sd3: 2 actors, 2 critics; td3: 1 actor, clipped double Q; ddpg: 1 and 1; ppo: brax PPO;
    # cmaes: CMA-ES over the reflex controller's parameters (the es section)
    algorithm: str = "sd3"
    actor_hidden: tuple = (256, 128, 64)  # actor MLP widths
    critic_hidden: tuple = (256, 128, 64)  # critic MLP widths (on concat(obs, action))
    actor_learning_rate: float = 1e-4  # Adam
    # the actor's learning rate decays (cosine) from actor_learning_rate to actor_learning_rate x
    # actor_lr_final_fraction over its first this many updates, then stays there (0: constant);
    # issue 32's lever against a policy that walks and then unlearns it
    actor_lr_decay_updates: int = 0
    actor_lr_final_fraction: float = 0.1  # the actor's step at the decay's end, as a fraction of the initial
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
    # issue 32's levers on the representation (the default run's collapse began with the latent):
    # a Polyak copy of the autoencoder, moved by this fraction at each of its updates, encodes the
    # TD target's next states (SAC-AE's target encoder, its tau 0.05); 0: the online encoder does
    ae_target_tau: float = 0.0
    # the latent through tanh, bounded to (-1, 1) (SAC-AE bounds its encoder's output the same way)
    ae_latent_tanh: bool = False

    # gait adjustment (atsd3_jax.agents.residual): "reflex" makes the policy's actions corrections in
    # [-residual_scale, residual_scale] added to osim-rl's reflex controller's excitations (clipped
    # to [0, 1]); "none": the policy's actions are the excitations (the paper). With an exoskeleton
    # (env.exo), "reflex" drives the muscles and the policy commands the exoskeleton alone, in [-1, 1]
    # x each torque's peak (residual_scale unused, residual_penalty pulls towards no torque)
    base_controller: str = "none"
    # the reflex controller of base_controller: reflex and of train.warmup_actions: reflex
    base_params: str = "params_2D"  # the reflex parameters: a shipped set (atsd3_jax/data) or a file
    base_mode: str = "2d"  # reflex controller: 2d (37 parameters), 3d (46), 3d_steer (52), 3d_yaw (56), 3d_phase (111)
    base_fix_quirks: bool = False  # the fixed versions of osim-rl's two controller quirks
    residual_scale: float = 0.2  # largest correction per excitation (per reflex parameter with reflex_params)
    # what the residual corrects under base_controller reflex: excitations (added to the reflex
    # controller's), or reflex_params (offsets to the reflex parameters at each step, in parameter
    # units: the policy modulates the reflex loops, which still make the excitations; no exoskeleton)
    residual_space: str = "excitations"
    # with residual_space reflex_params: these reflex parameters (atsd3_jax.agents.reflex.PARAM_NAMES,
    # e.g. knee_tgt) take offsets up to residual_wide_scale instead of residual_scale: the policy's
    # action on them is scaled by residual_wide_scale / residual_scale, so residual_penalty charges
    # a full offset on them as on the others (issue 33's wider bound on the knee and ankle targets)
    residual_wide_params: tuple = ()
    residual_wide_scale: float = 0.5  # parameter units (knee_tgt: 15 deg per unit, ankle_tgt: 20)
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
    # how sigma adapts: plappert (x or / param_noise_alpha per adaptation, Plappert et al. 2017 and
    # Table 2), or proportional (sigma x delta / d, within x/ 10: the distance is about linear in sigma
    # below saturation, so it reaches the sigma of d = delta in a few adaptations where Plappert's
    # rule needs log(sigma_0 / sigma*) / log(alpha), 240 for a trained AT_SD3 actor from 1.55)
    param_noise_adaptation: str = "plappert"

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

    def checks(self, config: Config) -> list[tuple[str, bool, str]]:
        """(key, whether its value is possible, what it must be) for each key of this section, with
        the other sections as ``config`` has them; ``validate`` raises on the first impossible one."""
        a, t = config.agent, config.train
        return [
            ("agent.algorithm", a.algorithm in ALGORITHMS, f"one of {', '.join(ALGORITHMS)}"),
            ("agent.actor_hidden", len(a.actor_hidden) >= 1 and min(a.actor_hidden) >= 1, "positive widths"),
            ("agent.critic_hidden", len(a.critic_hidden) >= 1 and min(a.critic_hidden) >= 1, "positive widths"),
            ("agent.actor_learning_rate", a.actor_learning_rate > 0, "> 0"),
            ("agent.actor_lr_decay_updates", a.actor_lr_decay_updates >= 0, ">= 0 (0: a constant learning rate)"),
            ("agent.actor_lr_final_fraction", 0 <= a.actor_lr_final_fraction <= 1, "in [0, 1]"),
            ("agent.critic_learning_rate", a.critic_learning_rate > 0, "> 0"),
            ("agent.batch_size", a.batch_size >= 1, ">= 1"),
            ("agent.gamma", 0 <= a.gamma <= 1, "in [0, 1]"),
            ("agent.n_step", a.n_step >= 1, ">= 1"),
            ("agent.tau", 0 < a.tau <= 1, "in (0, 1]"),
            ("agent.ae_target_tau", 0 <= a.ae_target_tau <= 1, "in [0, 1] (0: no target encoder)"),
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
            ("agent.attention_critic", 0 <= a.attention_critic < a.num_critics,
             f"a critic index below {a.num_critics}"),
            ("agent.attention_actor", a.attention_actor or a.attention, "true unless agent.attention is true"),
            ("agent.ae_encoder_hidden", len(a.ae_encoder_hidden) >= 1 and min(a.ae_encoder_hidden) >= 1,
             "positive widths"),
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
            ("agent.residual_wide_params", not a.residual_wide_params or a.residual_space == "reflex_params",
             "empty unless agent.residual_space is reflex_params"),
            ("agent.residual_wide_params", _reflex_param_names_fit(a.residual_wide_params, a.base_mode),
             f"distinct names of {a.base_mode}'s reflex parameters (atsd3_jax.agents.reflex.PARAM_NAMES)"),
            ("agent.residual_wide_scale", a.residual_wide_scale > 0, "> 0"),
            ("agent.exo_command_scale", 0 < a.exo_command_scale <= 1, "in (0, 1]"),
            ("agent.residual_penalty", a.residual_penalty >= 0, ">= 0"),
            ("agent.base_params", (a.base_controller == "none" and t.warmup_actions != "reflex")
             or _reflex_params_fit(a.base_params, a.base_mode),
             f"a shipped parameter set ({shipped_sets()}) or a file, with {a.base_mode}'s parameter count"),
            ("agent.base_controller", a.base_controller == "none" or a.algorithm != "cmaes",
             "'none' with agent.algorithm cmaes (the reflex controller is the policy there)"),
            ("agent.base_controller", a.base_controller == "none" or config.env_name == "l2m2019",
             "'none' unless env_name is l2m2019 (the reflex controller reads the leg's observation)"),
            ("agent.param_noise_sigma", a.param_noise_sigma > 0, "> 0"),
            ("agent.param_noise_delta", a.param_noise_delta > 0, "> 0"),
            ("agent.param_noise_alpha", a.param_noise_alpha > 1, "> 1"),
            ("agent.param_noise_interval", a.param_noise_interval >= 1, ">= 1"),
            ("agent.param_noise_adaptation", a.param_noise_adaptation in PARAM_NOISE_ADAPTATIONS,
             f"one of {', '.join(PARAM_NOISE_ADAPTATIONS)}"),
            ("agent.exo_human_residual", not a.exo_human_residual or (a.base_controller == "reflex"
             and exo_enabled(config.env)), "false unless agent.base_controller is reflex and env.exo has actuators"),
            ("agent.bc_warmup_updates", a.bc_warmup_updates >= 0, ">= 0"),
            ("agent.bc_weight", a.bc_weight >= 0, ">= 0"),
            ("agent.bc_weight", (a.bc_weight == 0 and a.bc_warmup_updates == 0) or a.base_controller == "none",
             "0 with agent.base_controller reflex (a residual's pull to the reflex gait is agent.residual_penalty)"),
            ("agent.bc_labels", a.bc_labels in BC_LABELS, f"one of {', '.join(BC_LABELS)}"),
            ("agent.bc_labels", a.bc_labels != "reflex" or (t.warmup_actions == "reflex"
             and (a.bc_weight > 0 or a.bc_warmup_updates > 0)),
             "'actions' unless train.warmup_actions is reflex (the reflex walker that labels the states) and "
             "agent.bc_weight or agent.bc_warmup_updates is > 0 (a cloning term that uses them)"),
            ("agent.algorithm", a.algorithm != "cmaes" or config.env_name == "l2m2019",
             "cmaes only with env_name l2m2019 (the reflex controller reads the leg's observation)"),
        ]  # fmt: skip

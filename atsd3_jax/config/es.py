"""``es.*``: CMA-ES over osim-rl's reflex controller."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from atsd3_jax.config.agent import REFLEX_PARAM_COUNT, shipped_params_path, shipped_sets

if TYPE_CHECKING:
    from atsd3_jax.config import Config

ES_FITNESS = ("return", "distance", "pace")


@dataclass(frozen=True)
class ESConfig:
    """CMA-ES (evosax) over osim-rl's reflex controller (``atsd3_jax.agents.cmaes.es``), used when
    ``agent.algorithm`` is ``cmaes``. From ``train``: seed, num_devices, watchdog and checkpoints
    (``train.checkpoint_every_chunks`` counts generations)."""

    # reflex controller mode: 2d (37 parameters, hip ab/adduction fixed), 3d (46), 3d_steer (52: 3d
    # plus heading-error and yaw-rate feedback into the placement targets, atsd3_jax.agents.reflex),
    # 3d_yaw (56: 3d_steer plus a yaw torque asked of the hip ab/adductors), or 3d_phase (111: 3d_yaw
    # plus a constant excitation offset per muscle in each of five parts of the gait cycle)
    controller: str = "3d"
    fix_quirks: bool = False  # the fixed versions of osim-rl's two controller quirks (atsd3_jax.agents.reflex)
    # start mean: a shipped set (params_2D, params_3D_init, ...) or a file; 37 values pad to 46 with 1.0,
    # and 46, 52 or 56 to the controller's count with 0.0 (the extensions off)
    init_params: str = "params_3D_init"
    # which parameters move: all, frontal (the 9 frontal-plane ones, and with 3d_steer / 3d_yaw /
    # 3d_phase their 6 / 10 / 10 steering and yaw ones too), steering (those alone), or phase
    # (3d_phase's 55 offsets alone); the rest stay at the start
    optimise: str = "all"
    # one parameter set per leg (right, then left; 2x the count), both starting from init_params (or
    # a file of 2x the count): an asymmetric controller, for a patient whose legs differ
    per_leg: bool = False
    population: int = 16  # candidates per generation
    sigma: float = 0.05  # initial CMA-ES step size, in parameter units
    generations: int = 100  # run length (raise it on --resume to continue); 0 records init_params as the policy
    episodes: int = 2  # episodes per candidate (reset keys shared by the candidates, new each generation)
    # every generation's episodes start from the same reset keys (drawn once from train.seed):
    # common random numbers across the whole run, so that candidates of different generations, and
    # the best-so-far, are compared on the same starts; False: new starts every generation
    fixed_episodes: bool = False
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
    # the gait term per second alive: each episode's time integral of that distance / its time alive x
    # episode_seconds, so an episode that falls is charged its gait over the whole episode and a fall
    # no longer shortens what the gait costs (False: the integral over the time alive)
    gait_per_second: bool = False
    # minus this x time integral of the squared pelvis yaw rate (rad²/s; every fitness): a 3-D walker
    # whose pelvis, which turns with the stance foot (no hip rotation), keeps still in yaw
    yaw_weight: float = 0.0
    excitation_noise: float = 0.0  # std of white noise on every excitation in the rollouts (robustness); 0: none
    noise_free_episodes: int = 0  # of each candidate's episodes, the first this many run without that noise
    # a curriculum on the env's training wheels (env.assist_stiffness / assist_damping): their gains
    # run at a scale that starts at 1 and is multiplied by assist_decay after each generation in which
    # at least assist_advance_at of the population's episodes walked the whole episode; below
    # assist_floor it goes to 0. Each change of the scale restarts the best-so-far, so the run's
    # policy is the best candidate at the last scale. 1 = the gains stay as configured
    assist_decay: float = 1.0
    assist_advance_at: float = 0.5  # the population's fraction of full episodes that lowers the scale
    assist_floor: float = 0.1  # a scale below this becomes 0 (no training wheels)

    def checks(self, config: Config) -> list[tuple[str, bool, str]]:
        """(key, whether its value is possible, what it must be) for each key of this section, with
        the other sections as ``config`` has them; ``validate`` raises on the first impossible one."""
        a, e = config.agent, config.es
        wheels = getattr(config.env, "assisted", False)  # the env has training wheels to take off
        return [
            ("es.controller", e.controller in REFLEX_PARAM_COUNT, f"one of {', '.join(REFLEX_PARAM_COUNT)}"),
            ("es.optimise", e.optimise in ("all", "frontal", "steering", "phase") and (e.optimise == "all" or
             e.controller != "2d") and (e.optimise != "steering" or e.controller in ("3d_steer", "3d_yaw", "3d_phase"))
             and (e.optimise != "phase" or e.controller == "3d_phase"),
             "'all', 'frontal' (needs a 3-D es.controller), 'steering' (needs 3d_steer, 3d_yaw or 3d_phase) or "
             "'phase' (needs 3d_phase)"),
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
            ("es.assist_decay", 0 < e.assist_decay <= 1 and (e.assist_decay == 1 or wheels),
             "in (0, 1], and below 1 only with training wheels (env.assist_stiffness / assist_damping)"),
            ("es.assist_advance_at", 0 < e.assist_advance_at <= 1, "in (0, 1]"),
            ("es.assist_floor", 0 <= e.assist_floor < 1, "in [0, 1)"),
            ("es.init_params", a.algorithm != "cmaes" or shipped_params_path(e.init_params).is_file(),
             f"a shipped parameter set ({shipped_sets()}) or a file"),
        ]  # fmt: skip

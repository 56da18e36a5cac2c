"""Batched CMA-ES (evosax) over the reflex controller's parameters: ``agent.algorithm = cmaes``.

One generation is one jitted program: evosax's ``ask``, the rollout of every candidate in
``es.episodes`` envs (population x episodes env batch, sharded over the local devices, a
``lax.while_loop`` over the control steps with ``atsd3_jax.agents.reflex`` in the loop that ends when every
episode has fallen), the fitness, and ``tell``. The episodes of a generation share their reset
keys across candidates (common random numbers), and new keys are drawn every generation, or with
``es.fixed_episodes`` the same keys serve every generation (common random numbers across the run).

Fitness (maximised; evosax minimises its negative), per episode, averaged over the episodes:
- ``return``: the env's episode return up to the fall or the end (with the reflex presets, L2M2019's
  R_b at difficulty 0: alive bonus, footstep reward, velocity and effort penalties; osim-rl's own
  CMA-ES scripts optimise -(this reward)), or
- ``distance``: the pelvis' forward travel plus ``es.alive_weight`` per second alive;
then minus ``es.effort_weight`` x the time integral of the mean squared excitation,
``es.metabolic_weight`` x the time integral of the env's metabolic proxy (``metrics["metabolic"]``)
and ``es.gait_weight`` x the time integral of the squared distance from the normative joint curves
in SDs (``metrics["gait_deviation"]``: its mean over a cycle is the squared RMSE that ``atsd3
evaluate`` reports), which moves the reflex gait towards Schwartz 2008's (with ``es.gait_per_second``
that integral over the time alive is scaled to the whole episode, so that falling early does not
cut the gait's cost), and ``es.yaw_weight`` x the
time integral of the squared pelvis yaw rate (rad²/s: the 3-D leg has no hip rotation, so its
pelvis turns with the stance foot, and a foot that spins on the ground ends the walk).

A run (``atsd3_jax.agents.cmaes.train``) is one generation per chunk; its policy is the best
candidate seen, as a stateful reflex policy (``atsd3_jax.agents.cmaes.checkpoint``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

import envs
from atsd3_jax.agents import reflex
from atsd3_jax.config import Config
from atsd3_jax.training import sharding
from atsd3_jax.training.checkpoint import abstract_like
from envs.l2m2019 import MAP_SIZE, with_assist_scale
from envs.wrappers import is_stable

YAW_RATE = MAP_SIZE + 8  # the observation's pelvis yaw rate (rad/s)
# The 9 frontal-plane parameters (LocoCtrl's 3-D tail: theta_tgt_f ... HAD_6_PG).
FIXED_EPISODES_STREAM = 0x5EED  # folded into train.seed's key for es.fixed_episodes' reset keys
FRONTAL = tuple(range(reflex.NUM_PARAMS["2d"], reflex.NUM_PARAMS["3d"]))


@struct.dataclass
class ESState:
    strategy: Any  # evosax CMA_ES state (mean, std, paths, covariance, best solution and fitness)
    key: jax.Array
    generation: jax.Array  # generations done


def initial_params(config: Config) -> np.ndarray:
    """The start mean as full controller parameters: ``es.init_params`` (37 values pad to 46 with 1.0,
    osim-rl's params_3D_init); with ``es.per_leg`` one set per leg, right then left (a single set
    is used for both)."""
    es = config.es
    n = reflex.NUM_PARAMS[es.controller]
    values = reflex.load_params(es.init_params)
    legs = 2 if es.per_leg and len(values) in (2 * reflex.NUM_PARAMS["2d"], 2 * n) else 1
    sets = values.reshape(legs, -1)
    if sets.shape[1] == reflex.NUM_PARAMS["2d"] and n > sets.shape[1]:
        sets = np.concatenate([sets, np.ones((legs, reflex.NUM_PARAMS["3d"] - sets.shape[1]))], axis=1)
    if sets.shape[1] in (reflex.NUM_PARAMS[m] for m in ("3d", "3d_steer", "3d_yaw")) and n > sets.shape[1]:
        sets = np.concatenate([sets, np.zeros((legs, n - sets.shape[1]))], axis=1)  # extensions off
    if sets.shape[1] != n:
        counts = f"{n} (or {2 * n}, one set per leg, with es.per_leg)"
        raise ValueError(f"config key 'es.init_params': {es.init_params!r} holds {len(values)} values, "
                         f"the {es.controller} controller takes {counts}")  # fmt: skip
    return np.tile(sets.reshape(-1), 2 // legs) if es.per_leg else sets.reshape(-1)


def optimised_indices(config: Config) -> np.ndarray:
    """Which controller parameters CMA-ES moves (``es.optimise``), on both legs' sets with
    ``es.per_leg``; the others stay at the start."""
    n = reflex.NUM_PARAMS[config.es.controller]
    extension = reflex.extension_indices(config.es.controller)
    chosen = {"all": range(n), "frontal": FRONTAL + extension, "steering": extension, "phase": reflex.FEEDFORWARD}
    one = np.array(chosen[config.es.optimise])
    return np.concatenate([one, one + n]) if config.es.per_leg else one


def make_controller(config: Config) -> reflex.ReflexController:
    return reflex.ReflexController(config.es.controller, fix_quirks=config.es.fix_quirks)


def episode_steps(config: Config, env) -> int:
    return max(1, round(config.es.episode_seconds / env.dt))


def rollout_stats(
    env, controller: reflex.ReflexController, steps: int, sharding_of=None, excitation_noise: float = 0.0
) -> Callable:
    """``(params [B, n], keys [B]) -> per-episode statistics [B]`` of closed-loop reflex episodes in
    one env batch, with nothing counted after a fall (``done`` without truncation). The batch steps
    in a ``lax.while_loop`` that ends at ``steps`` or as soon as every episode has fallen (early
    generations fall within 1-2 s: that saves most of a 10 s rollout). ``sharding_of(x)`` constrains
    the batch's arrays (the env batch split over the devices). ``excitation_noise``: std of white
    Gaussian noise added to every excitation at every step (drawn from the episode's key, so
    candidates sharing a reset key share the noise too), clipped to [0, 1]; ``run(params, keys,
    noise_scale)`` may scale it per episode ([B], e.g. 0 for noise-free episodes), and
    ``assist_scale`` (a scalar) scales the env's training wheels (``info["assist_scale"]``)."""
    pelvis_x = _pelvis_x_index(env)
    constrain = sharding_of or (lambda x: x)
    reset, step = jax.vmap(env.reset), jax.vmap(env.step)
    init_ctrl, step_ctrl = jax.vmap(controller.init), jax.vmap(controller.step)

    def run(params, keys, noise_scale=None, assist_scale=None):
        state = reset(constrain(keys))
        if assist_scale is not None:
            state = with_assist_scale(state, assist_scale)
        noise_std = excitation_noise * (jnp.ones(keys.shape[0]) if noise_scale is None else noise_scale)
        x0 = state.data.qpos[:, pelvis_x]

        def body(carry):
            t, state, ctrl, alive, acc = carry
            ctrl, excitation = step_ctrl(ctrl, state.obs)
            if excitation_noise > 0:
                noise = jax.vmap(lambda k: jax.random.normal(jax.random.fold_in(k, t), excitation.shape[-1:]))(keys)
                excitation = jnp.clip(excitation + noise_std[:, None] * noise, 0.0, 1.0)
            nxt = step(state, constrain(excitation))
            fell = (nxt.done > 0) & (nxt.info["truncation"] == 0)
            stable = is_stable(nxt)  # an exploded step ends the episode and counts nothing
            live = alive.astype(jnp.float32)

            def integral(name, per_step):
                return acc[name] + jnp.where(alive & stable, per_step, 0.0)

            acc = {
                "return": integral("return", nxt.reward),
                "alive_steps": acc["alive_steps"] + live,
                "effort": integral("effort", jnp.mean(excitation**2, axis=-1) * env.dt),
                "metabolic": integral("metabolic", nxt.metrics["metabolic"] * env.dt),
                "gait_deviation": integral("gait_deviation", nxt.metrics["gait_deviation"] * env.dt),
                "yaw_rate_sq": integral("yaw_rate_sq", nxt.obs[:, YAW_RATE] ** 2 * env.dt),
                "distance": jnp.where(alive & stable, nxt.data.qpos[:, pelvis_x] - x0, acc["distance"]),
            }
            return t + 1, nxt, ctrl, alive & ~fell & stable, acc

        def cond(carry):
            t, _, _, alive, _ = carry
            return (t < steps) & jnp.any(alive)

        zero = jnp.zeros(keys.shape[0], jnp.float32)
        acc = {"return": zero, "alive_steps": zero, "effort": zero, "metabolic": zero, "gait_deviation": zero,
               "yaw_rate_sq": zero, "distance": zero}  # fmt: skip
        alive = jnp.ones(keys.shape[0], bool)
        carry = (jnp.zeros((), jnp.int32), state, init_ctrl(params), alive, acc)
        t, _, _, alive, acc = jax.lax.while_loop(cond, body, carry)
        alive_s = acc["alive_steps"] * env.dt
        speed = acc["distance"] / jnp.maximum(alive_s, env.dt)
        return {**acc, "alive_s": alive_s, "walked_full": alive & (t >= steps), "speed": speed}

    return run


def _pelvis_x_index(env) -> int:
    m = env.mj_model
    return int(m.jnt_qposadr[m.joint("pelvis_tx").id])


def next_assist_scale(scale: float, walked_full: float, config: Config) -> float:
    """The training wheels' scale for the next generation (``es.assist_decay``): ``scale`` x the
    decay once ``walked_full`` (the population's fraction of full episodes) reaches
    ``es.assist_advance_at``, and 0 below ``es.assist_floor``."""
    es = config.es
    if es.assist_decay == 1.0 or scale == 0.0 or walked_full < es.assist_advance_at:
        return scale
    lower = scale * es.assist_decay
    return lower if lower >= es.assist_floor else 0.0


def fitness_of(config: Config, stats: dict[str, jax.Array]) -> jax.Array:
    """The candidates' fitness (``es.fitness``) from :func:`rollout_stats`' episode statistics.
    ``pace`` credits forward travel up to the target pace (``env.constant_target_speed`` x time
    alive) and subtracts any travel beyond it, so the search walks at the target speed, not faster."""
    es = config.es
    if es.fitness == "return":
        base = stats["return"]
    else:
        travel = stats["distance"]
        if es.fitness == "pace":
            pace = config.env.constant_target_speed * stats["alive_s"]
            travel = jnp.minimum(travel, pace) - jnp.maximum(travel - pace, 0.0)
        base = travel + es.alive_weight * stats["alive_s"]
    costs = es.effort_weight * stats["effort"] + es.metabolic_weight * stats["metabolic"]
    gait = stats["gait_deviation"]
    if es.gait_per_second:  # the episode's mean over its time alive, charged for the whole episode
        gait = gait / jnp.maximum(stats["alive_s"], 1e-6) * es.episode_seconds
    return base - costs - es.gait_weight * gait - es.yaw_weight * stats["yaw_rate_sq"]


class ReflexES:
    """CMA-ES over the reflex parameters for one config; ``generation`` is one jitted program."""

    def __init__(self, config: Config):
        from evosax.algorithms import CMA_ES

        self.config = config
        self.env = envs.load(config.env_name, config=config.env)
        self.controller = make_controller(config)
        self.start = jnp.asarray(initial_params(config), jnp.float32)
        self.indices = optimised_indices(config)
        es = config.es
        self.strategy = CMA_ES(population_size=es.population, solution=jnp.zeros(len(self.indices)))
        self.strategy_params = self.strategy.default_params.replace(std_init=jnp.asarray(es.sigma, jnp.float32))
        self.steps = episode_steps(config, self.env)
        self.mesh = sharding.make_mesh(config.train.num_devices)
        sharding.check_divisible(self.mesh, **{"es.population * es.episodes": es.population * es.episodes})
        split = sharding.split_axis(self.mesh, 0, 1)
        self._rollout = rollout_stats(
            self.env, self.controller, self.steps, lambda x: jax.lax.with_sharding_constraint(x, split),
            es.excitation_noise,
        )  # fmt: skip
        self._generation = jax.jit(self._generation_fn, donate_argnums=0)
        self.compile_s = 0.0

    @property
    def batch_size(self) -> int:
        return self.config.es.population * self.config.es.episodes

    @property
    def env_steps_per_generation(self) -> int:
        return self.batch_size * self.steps

    def full_params(self, x: jax.Array) -> jax.Array:
        """Controller parameters [..., n] from the optimised coordinates [..., k]."""
        return jnp.broadcast_to(self.start, (*x.shape[:-1], len(self.start))).at[..., self.indices].set(x)

    def init(self, seed: int) -> ESState:
        """The first generation's state as a restored checkpoint holds it: replicated over the mesh
        and without weak types (evosax starts some fields from Python scalars), so that a resumed
        run's generation program is its first run's, from the compilation cache."""
        key, k_init = jax.random.split(jax.random.PRNGKey(seed))
        mean = self.start[self.indices]
        state = ESState(self.strategy.init(k_init, mean, self.strategy_params), key, jnp.zeros((), jnp.int32))
        state = jax.tree.map(lambda x: jnp.asarray(x, dtype=x.dtype), state)
        return jax.device_put(state, sharding.replicated(self.mesh))

    def abstract_state(self) -> ESState:
        abstract = jax.eval_shape(self.init, 0)
        rep = sharding.replicated(self.mesh)
        return abstract_like(abstract, jax.tree.map(lambda _: rep, abstract))

    def evaluate(self, params: jax.Array, keys: jax.Array, assist_scale=None) -> dict[str, jax.Array]:
        """Statistics of candidates [P, n] x episode keys [E] -> [P, E] arrays (one sharded batch);
        ``assist_scale``: the training wheels' scale (default: the env's gains as configured)."""
        p, e = params.shape[0], keys.shape[0]
        flat_params = jnp.repeat(params, e, axis=0)
        flat_keys = jnp.tile(keys, (p, 1))
        noisy = (jnp.arange(e) >= self.config.es.noise_free_episodes).astype(jnp.float32)
        stats = self._rollout(flat_params, flat_keys, jnp.tile(noisy, p), assist_scale)
        return jax.tree.map(lambda v: v.reshape(p, e), stats)

    def episode_keys(self, key: jax.Array) -> jax.Array:
        """A generation's ``es.episodes`` reset keys: split from ``key`` (the generation's own), or
        with ``es.fixed_episodes`` the same ones every generation, drawn from ``train.seed``."""
        if self.config.es.fixed_episodes:
            key = jax.random.fold_in(jax.random.PRNGKey(self.config.train.seed), FIXED_EPISODES_STREAM)
        return jax.random.split(key, self.config.es.episodes)

    def _generation_fn(self, state: ESState, assist_scale: jax.Array):
        key, k_ask, k_episodes, k_tell = jax.random.split(state.key, 4)
        population, strategy = self.strategy.ask(k_ask, state.strategy, self.strategy_params)
        keys = self.episode_keys(k_episodes)
        stats = self.evaluate(self.full_params(population), keys, assist_scale)
        fitness = fitness_of(self.config, stats).mean(axis=1)
        fitness = jnp.where(jnp.isfinite(fitness), fitness, -1e6)
        strategy, _ = self.strategy.tell(k_tell, population, -fitness, strategy, self.strategy_params)
        best = jnp.argmax(fitness)

        def per_step(integral, alive_s):
            return integral.sum() / jnp.maximum(alive_s.sum(), self.env.dt)

        metrics = {
            "fitness_best": fitness[best],
            "fitness_mean": fitness.mean(),
            "fitness_best_so_far": -strategy.best_fitness,
            "survival": stats["alive_s"].mean() / (self.steps * self.env.dt),
            "walked_full": stats["walked_full"].mean(),
            "walked_full_best": stats["walked_full"][best].mean(),
            "distance_mean": stats["distance"].mean(),
            "distance_best": stats["distance"][best].mean(),
            "speed_best": stats["speed"][best].mean(),
            "return_best": stats["return"][best].mean(),
            # the metabolic proxy per control step while alive (the env's metrics["metabolic"])
            "metabolic_best": per_step(stats["metabolic"][best], stats["alive_s"][best]),
            "metabolic_mean": per_step(stats["metabolic"], stats["alive_s"]),
            # the RMSE (SD) from the normative curves over the alive steps (metrics["gait_deviation"])
            "gait_rmse_sd_best": jnp.sqrt(per_step(stats["gait_deviation"][best], stats["alive_s"][best])),
            "gait_rmse_sd_mean": jnp.sqrt(per_step(stats["gait_deviation"], stats["alive_s"])),
            # the RMS pelvis yaw rate (rad/s) over the alive steps
            "yaw_rate_rms_best": jnp.sqrt(per_step(stats["yaw_rate_sq"][best], stats["alive_s"][best])),
            "yaw_rate_rms_mean": jnp.sqrt(per_step(stats["yaw_rate_sq"], stats["alive_s"])),
            "sigma": strategy.std,
            **({"assist_scale": assist_scale} if getattr(self.config.env, "assisted", False) else {}),
        }
        return ESState(strategy, key, state.generation + 1), metrics

    def generation(self, state: ESState, assist_scale: float = 1.0) -> tuple[ESState, dict[str, jax.Array]]:
        """One generation, the training wheels at ``assist_scale`` (:func:`next_assist_scale`)."""
        scale = jnp.asarray(assist_scale, jnp.float32)
        if not self.compile_s:
            start = time.perf_counter()
            compiled = self._generation.lower(state, scale).compile()
            self.compile_s = time.perf_counter() - start
            self._generation = compiled
        return self._generation(state, scale)

    @staticmethod
    def restart_best(state: ESState) -> ESState:
        """``state`` with no best candidate yet (the next generation's best becomes it)."""
        strategy = state.strategy.replace(best_fitness=jnp.full_like(state.strategy.best_fitness, jnp.inf))
        return state.replace(strategy=strategy)

    def best_params(self, state: ESState) -> np.ndarray:
        """The best candidate seen so far (full controller parameters); the start before any generation."""
        strategy = state.strategy
        best = jnp.where(jnp.isfinite(strategy.best_fitness), strategy.best_solution, strategy.mean)
        return np.asarray(self.full_params(best))

    def mean_params(self, state: ESState) -> np.ndarray:
        return np.asarray(self.full_params(state.strategy.mean))

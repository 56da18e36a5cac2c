"""The training loop: jit-compiled chunks of batched env steps, replay inserts and SD3-family updates.

One chunk is one ``jax.jit`` call: a ``lax.scan`` over ``train.steps_per_chunk`` steps of the
``train.num_envs`` batched envs; each step acts (uniform random actions during the first
``train.warmup_transitions`` transitions, or the reflex walker's excitations with
``train.warmup_actions: reflex``, or the policy from the start with ``policy``; then the policy
with Gaussian exploration noise or parameter noise), adds the new observations to the
running observation statistics, inserts the transitions into the replay buffer and runs learner
updates at ``train.replay_ratio`` updates per transition (from ``train.learning_starts``
transitions on; by default the end of the warm-up). Seeds are vmapped
(``train.num_seeds`` independent runs in one program, purejaxrl style); the env batch and the
replay buffer are sharded over the local devices. An env that ends restarts from a state drawn
before the chunk by a program of its own (``train_starts``, which also gives the initial state), so
the chunk's program holds no env reset.
Python runs only between chunks: logging, deterministic evaluation, the watchdog.
"""

from __future__ import annotations

import concurrent.futures
import functools
import math
import os
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from atsd3_jax.agents.residual import policy_env, training_env
from atsd3_jax.agents.sd3 import param_noise
from atsd3_jax.agents.sd3 import replay_buffer as rb
from atsd3_jax.agents.sd3.best import BestPolicies
from atsd3_jax.agents.sd3.checkpoint import abstract_items, state_items, zero_fillable
from atsd3_jax.agents.sd3.learner import LearnerState, make_learner
from atsd3_jax.analysis import gait
from atsd3_jax.config import OFF_POLICY, Config
from atsd3_jax.training import program_cache, runtime, sharding
from atsd3_jax.training.checkpoint import Checkpoints
from atsd3_jax.training.loop import (
    CheckpointSchedule,
    Chunk,
    Position,
    TrainResult,
    resume_position,
    run_chunks,
)
from atsd3_jax.training.program_cache import CachedProgram, ProgramCache
from atsd3_jax.training.run_dir import RunDir, StopRequest
from atsd3_jax.training.watchdog import Watchdog
from envs.gait_reward import load_normative
from envs.l2m2019 import ASSIST_SCALE, with_assist_scale
from envs.mjx_env import State
from envs.wrappers import AutoResetWrapper, VmapWrapper, with_starts, without_starts


@struct.dataclass
class TrainState:
    """Everything one seed's run carries between chunks (stacked over seeds on axis 0)."""

    learner: LearnerState
    buffer: rb.ReplayBufferState
    env_state: State
    key: jax.Array
    noise: param_noise.ParamNoiseState | None = None  # with agent.param_noise: per-env perturbed actors


class Trainer:
    """Builds and compiles the pieces of a run from a ``Config``; holds no run state itself."""

    def __init__(self, config: Config):
        self.config = config
        self._abstract_state: TrainState | None = None
        self._abstract_starts: State | None = None
        agent, train = config.agent, config.train
        if agent.algorithm not in OFF_POLICY:
            raise ValueError(f"Trainer runs {', '.join(OFF_POLICY)}, not agent.algorithm={agent.algorithm!r}")
        base_env = policy_env(config)  # the env, or the env under the reflex controller
        self.base_env = base_env
        # with the reflex walker alongside for its prior data; an ended env restarts from a start drawn
        # before the chunk (``_starts_one``): no reset inside the chunk's program
        self._auto_reset = AutoResetWrapper(training_env(config), pooled_starts=True)
        self.env = VmapWrapper(self._auto_reset)
        self.eval_env = VmapWrapper(base_env)
        self.obs_size, self.action_size = base_env.observation_size, base_env.action_size
        self.action_low, self.action_high = float(base_env.action_low), float(base_env.action_high)
        self.mesh = sharding.make_mesh(train.num_devices)
        sharding.check_divisible(
            self.mesh,
            **{"train.num_envs": train.num_envs, "train.buffer_capacity": train.buffer_capacity},
            **({"agent.batch_size": agent.batch_size} if self.mesh.size > 1 else {}),
        )
        mesh = self.mesh if self.mesh.size > 1 else None
        self.learner = make_learner(
            self.obs_size, self.action_size, agent, self.action_low, self.action_high, mesh, train.num_envs
        )
        self.networks = self.learner.networks
        zeros_obs = jnp.zeros((self.obs_size,), jnp.float32)
        zeros_action = jnp.zeros((self.action_size,))
        self.labels_reflex = agent.bc_labels == "reflex"  # the buffer keeps the reflex walker's labels
        label = zeros_action if self.labels_reflex else None
        self.example = rb.Transition(zeros_obs, zeros_action, jnp.zeros(()), jnp.ones(()), zeros_obs, label)
        self.obs_dtype = jnp.dtype(train.buffer_obs_dtype)
        self.eval_steps = train.eval_max_steps or base_env.episode_steps
        # on the gait env, the evaluation records joint angles and contacts for the cycle RMSE
        self.gait_norm = load_normative(config.env.gait_speed) if hasattr(base_env, "gait_record") else None
        self.update_start = update_start(config)

        # on one device the init, chunk and evaluation programs are exported once and reused by later
        # processes (atsd3_jax.training.program_cache: no tracing on a warm start); sharded runs trace them
        self.programs = ProgramCache(runtime.program_cache_dir() if self.mesh.size == 1 else None)
        self._program_key = program_cache.config_key(config)
        self._cached: dict[str, CachedProgram] = {}
        if self.mesh.size > 1:
            shardings, start_shardings = self.state_shardings(), self.starts_shardings()
            rep = sharding.replicated(self.mesh)
            self._starts = jax.jit(self._over_seeds(self._starts_one, (0, None)), out_shardings=start_shardings)
            self._init = jax.jit(self._over_seeds(self._init_one), out_shardings=shardings)
            self._chunk = jax.jit(
                self._over_seeds(self._chunk_one, (0, 0, None, None, None)),
                in_shardings=(shardings, start_shardings, rep, rep, rep),
                out_shardings=(shardings, rep),
                donate_argnums=0,
            )
            self._evaluate = jax.jit(self._over_seeds(self._evaluate_one))
        self._compiled_chunk = None
        self._chunk_build: concurrent.futures.Future | None = None
        self.compile_s: float | None = None
        self.compile_wait_s = 0.0  # seconds the first ``chunk`` call waited for the program

    def _program(self, name: str, fn: Callable, example: tuple, donate_argnums: tuple = ()) -> CachedProgram:
        """One of the run's programs on a single device, from the program cache or traced."""
        if name not in self._cached:
            self._cached[name] = self.programs.jit(name, fn, example, self._program_key, donate_argnums)
        return self._cached[name]

    def _starts_program(self) -> CachedProgram:
        example = (self.seed_keys(), np.int32(0))
        return self._program("train_starts", self._over_seeds(self._starts_one, (0, None)), example)

    def _init_program(self) -> CachedProgram:
        example = (self.seed_keys(), self.abstract_starts())
        return self._program("train_init", self._over_seeds(self._init_one), example)

    # ----- sizes and placement -----------------------------------------------------------------
    def buffer_bytes(self) -> int:
        """Replay memory of all seeds together."""
        return self.config.train.num_seeds * rb.memory_bytes(
            self.config.train.buffer_capacity, self.example, self.obs_dtype
        )

    def abstract_state(self) -> TrainState:
        """Shapes and dtypes of every seed's initial state (traced once: the env reset is costly to
        trace; on one device the init program's output, from the program cache)."""
        if self._abstract_state is None:
            if self.mesh.size == 1:
                self._abstract_state = self._init_program().out_spec
            else:
                init = self._over_seeds(self._init_one)
                self._abstract_state = jax.eval_shape(init, self.seed_keys(), self.abstract_starts())
        return self._abstract_state

    def abstract_starts(self) -> State:
        """Shapes and dtypes of every seed's restart states (``_starts_one``)."""
        if self._abstract_starts is None:
            if self.mesh.size == 1:
                self._abstract_starts = self._starts_program().out_spec
            else:
                starts = self._over_seeds(self._starts_one, (0, None))
                self._abstract_starts = jax.eval_shape(starts, self.seed_keys(), np.int32(0))
        return self._abstract_starts

    def starts_shardings(self):
        """Restart states placed as the env states: the env batch split over the mesh."""
        return jax.tree.map(lambda x: sharding.split_axis(self.mesh, 1, x.ndim), self.abstract_starts())

    def state_shardings(self):
        """Env batch and buffer split over the mesh (axis 1, after seeds); everything else replicated."""
        abstract = self.abstract_state()
        mesh = self.mesh

        def split(tree):
            return jax.tree.map(lambda x: sharding.split_axis(mesh, 1, x.ndim), tree)

        rep = jax.tree.map(lambda _: sharding.replicated(mesh), abstract)
        out = rep.replace(
            env_state=split(abstract.env_state),
            buffer=rep.buffer.replace(data=split(abstract.buffer.data)),
        )
        if abstract.noise is not None:
            out = out.replace(noise=rep.noise.replace(env_actor_params=split(abstract.noise.env_actor_params)))
        return out

    def empty_buffer(self) -> rb.ReplayBufferState:
        """Empty replay buffers for every seed, placed like the state's."""
        shardings = self.state_shardings().buffer
        seeds = self.config.train.num_seeds

        def empty():
            one = rb.init(self.config.train.buffer_capacity, self.example, self.obs_dtype)
            return jax.tree.map(lambda x: jnp.broadcast_to(x, (seeds, *x.shape)), one)

        return jax.jit(empty, out_shardings=shardings)()

    def seed_keys(self) -> jax.Array:
        base = jax.random.PRNGKey(self.config.train.seed)
        return jax.vmap(lambda s: jax.random.fold_in(base, s))(jnp.arange(self.config.train.num_seeds))

    def _over_seeds(self, fn: Callable, in_axes: tuple | int = 0) -> Callable:
        """``fn`` of one seed over the seeds' leading axis: ``jax.vmap``; with one seed, ``fn`` on it with
        the axis taken off and put back, the same shapes without a batching pass (under vmap, a loop's
        body is traced again until its carry's batching settles: 20 s of a leg evaluation's trace)."""
        if self.config.train.num_seeds > 1:
            return jax.vmap(fn, in_axes=in_axes)

        def one(*args):
            axes = in_axes if isinstance(in_axes, tuple) else (in_axes,) * len(args)
            args = [a if axis is None else jax.tree.map(lambda x: x[0], a) for a, axis in zip(args, axes, strict=True)]
            return jax.tree.map(lambda x: jnp.asarray(x)[None], fn(*args))

        return one

    # ----- one seed ----------------------------------------------------------------------------
    def _starts_one(self, key: jax.Array, salt: jax.Array) -> State:
        """Fresh states of one seed's training envs, a reset each: the initial states (``salt`` 0) and,
        before each chunk, where an env that ends in it restarts (``salt``: 1 + the chunk's first
        transition count, so a resumed run draws the same)."""
        k = jax.random.fold_in(jax.random.fold_in(key, 3), salt)
        return jax.vmap(self._auto_reset.env.reset)(jax.random.split(k, self.config.train.num_envs))

    def _init_one(self, key: jax.Array, starts: State) -> TrainState:
        k_learner, _, k_run = jax.random.split(jax.random.fold_in(key, 0), 3)
        n, agent = self.config.train.num_envs, self.config.agent
        learner = self.learner.init(k_learner)
        noise = None
        if agent.param_noise:
            noise = param_noise.init(learner.actor_params, jax.random.fold_in(key, 2), n, agent.param_noise_sigma)
        return TrainState(
            learner,
            rb.init(self.config.train.buffer_capacity, self.example, self.obs_dtype),
            jax.vmap(self._auto_reset.begin)(starts),
            k_run,
            noise,
        )

    def _chunk_one(
        self, state: TrainState, starts: State, env_steps: jax.Array, updates_from: jax.Array, assist_scale: jax.Array
    ):
        train = self.config.train
        assisted = ASSIST_SCALE in starts.info  # the env's training wheels, at this chunk's scale
        state = state.replace(env_state=with_assist_scale(state.env_state, assist_scale))
        starts = with_assist_scale(starts, assist_scale)
        n, low, high = train.num_envs, self.action_low, self.action_high
        empty_learner_metrics = jax.eval_shape(
            lambda ls, b, k: self.learner.update(ls, b, k)[1], state.learner, state.buffer, state.key
        )

        per_update, every = train.update_schedule

        def updates(learner_state, buffer, key):
            def one(ls, k):
                return self.learner.update(ls, buffer, k)

            learner_state, metrics = jax.lax.scan(one, learner_state, jax.random.split(key, per_update))
            return learner_state, jax.tree.map(jnp.mean, metrics)

        def no_updates(learner_state, buffer, key):
            return learner_state, jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), empty_learner_metrics)

        def step(carry, t):
            # the attention pairs of this step were drawn at the end of the previous one: a gather from
            # the buffer before the insert of the same step made XLA copy the whole buffer every step
            carry, pairs = carry
            key, k_act, k_random, k_update, k_pairs = jax.random.split(carry.key, 5)
            seen = env_steps + t * n
            obs = carry.env_state.obs
            noise = carry.noise
            if noise is None:
                explore = self.learner.explore(carry.learner, obs, k_act, pairs)
            else:
                explore = self.learner.perturbed_policy(carry.learner, noise.env_actor_params, obs, pairs)
            if train.warmup_actions == "reflex":  # the reflex walker's excitations, with white noise
                noise_std = train.warmup_noise * jax.random.normal(k_random, explore.shape)
                warmup = jnp.clip(carry.env_state.info["reflex_action"] + noise_std, low, high)
            else:
                warmup = jax.random.uniform(k_random, explore.shape, minval=low, maxval=high)
            warming_up = (seen < train.warmup_transitions) & (train.warmup_actions != "policy")
            action = jnp.where(warming_up, warmup, explore)
            nxt = without_starts(self.env.step(with_starts(carry.env_state, starts), action))
            terminal = nxt.done * (1.0 - nxt.info["truncation"])
            label = carry.env_state.info["reflex_action"] if self.labels_reflex else None  # DAgger's, at obs
            transition = rb.Transition(obs, action, nxt.reward, 1.0 - terminal, nxt.info["last_obs"], label)
            buffer = rb.add(carry.buffer, transition)
            learner_state = carry.learner
            freeze = self.config.agent.freeze_obs_stats_after
            if freeze == 0:
                learner_state = self.learner.update_stats(learner_state, obs)
            else:  # the statistics of the first ``freeze`` transitions only
                learner_state = jax.lax.cond(
                    seen < freeze, self.learner.update_stats, lambda state, _: state, learner_state, obs
                )
            # after the warm-up (and after a refill of a run resumed without its buffer: updates_from);
            # the same for every seed, so the cond stays a branch under the seeds' vmap
            due = (per_update > 0) & ((seen // n) % every == every - 1)
            do_update = (seen + n >= jnp.maximum(self.update_start, updates_from)) & due
            learner_state, learner_metrics = jax.lax.cond(
                do_update, updates, no_updates, learner_state, buffer, k_update
            )
            done = nxt.info["episode_done"]
            log = {
                "reward_mean": jnp.mean(nxt.reward),
                "episodes": jnp.sum(done),
                "return_sum": jnp.sum(nxt.info["finished_return"]),
                "length_sum": jnp.sum(nxt.info["finished_length"]),
                "updated": do_update.astype(jnp.float32),
                **{k: jnp.mean(v) for k, v in nxt.metrics.items()},
                **learner_metrics,
            }
            if noise is not None:  # adapted after the insert, for the next step (as the pairs below)
                noise = self._adapt_noise(learner_state, buffer, noise, seen // n + 1, jax.random.fold_in(k_act, 1))
                log["param_noise/sigma"] = noise.sigma
                log["param_noise/distance"] = noise.distance
            next_pairs = self.learner.representation.sample_pairs(buffer, k_pairs, n)
            return (TrainState(learner_state, buffer, nxt, key, noise), next_pairs), log

        first_pairs = None
        if self.learner.representation.attention:
            key, k_pairs = jax.random.split(state.key)
            first_pairs = self.learner.representation.sample_pairs(state.buffer, k_pairs, n)
            state = state.replace(key=key)
        (state, _), logs = jax.lax.scan(step, (state, first_pairs), jnp.arange(train.steps_per_chunk, dtype=jnp.int32))
        updated = jnp.sum(logs["updated"])
        metrics = {
            "episodes": jnp.sum(logs["episodes"]),
            "episode_return_mean": jnp.sum(logs["return_sum"]) / jnp.maximum(jnp.sum(logs["episodes"]), 1),
            "episode_length_mean": jnp.sum(logs["length_sum"]) / jnp.maximum(jnp.sum(logs["episodes"]), 1),
            "updates": updated * per_update,
            "unstable_resets": jnp.sum(logs["unstable_resets"]) * n,
        }
        for k, v in logs.items():
            if k.startswith("learner/"):
                metrics[k] = jnp.sum(v * logs["updated"]) / jnp.maximum(updated, 1)
            elif k.startswith(("reward", "param_noise", "residual", "exo/", "metabolic", "gait_deviation")):
                metrics[k] = jnp.mean(v)
        metrics["buffer_size"] = state.buffer.size
        if assisted:
            metrics[ASSIST_SCALE] = assist_scale
        stats = state.learner.obs_stats
        if stats is not None:  # their drift from chunk to chunk: what the features' inputs shift by
            metrics["obs_stats/mean_rms"] = jnp.sqrt(jnp.mean(stats.mean**2))
            metrics["obs_stats/std_rms"] = jnp.sqrt(jnp.mean(stats.std**2))
        return state, metrics

    def _adapt_noise(self, learner_state, buffer, noise, step_index, key):
        """Every ``param_noise_interval`` env steps: ``param_noise.adapt`` on a minibatch of states
        from the replay buffer (with their own attention pairs). Called after the step's insert:
        a gather from the buffer before it would make XLA copy the buffer."""
        agent = self.config.agent

        def adapt(noise):
            k_states, k_pairs, k_adapt = jax.random.split(key, 3)
            states = rb.sample(buffer, k_states, agent.batch_size).obs
            pairs = self.learner.representation.sample_pairs(buffer, k_pairs, agent.batch_size)

            def distance_of(perturbed):
                return self.learner.perturbation_distance(learner_state, perturbed, states, pairs)

            return param_noise.adapt(
                noise, learner_state.actor_params, distance_of, k_adapt, self.config.train.num_envs,
                agent.param_noise_delta, agent.param_noise_alpha, agent.param_noise_adaptation == "proportional",
            )  # fmt: skip

        due = (step_index > 0) & (step_index % agent.param_noise_interval == 0)
        return jax.lax.cond(due, adapt, lambda noise: noise, noise)

    def _evaluate_one(self, learner_state: LearnerState, buffer: rb.ReplayBufferState, key: jax.Array):
        """Deterministic episodes (the policy without noise), one per eval env, up to ``eval_steps``;
        with attention, the pairs come from ``buffer`` (fixed draws). On the gait env it also
        returns each step's joint angles, contacts and alive flags (``eval/trace_*``). Over-estimation:
        the critics' mean Q of the first state and action against the discounted return measured from
        there (``agent.gamma``; an episode cut at ``eval_steps`` misses gamma^T of its value)."""
        e = self.config.train.eval_envs
        env_state = self.eval_env.reset(jax.random.split(key, e))
        env_state = with_assist_scale(env_state, 0.0)  # judged without the training wheels
        zeros = jnp.zeros((e,))
        record = self.gait_norm is not None
        trace = {
            "angles": jnp.zeros((self.eval_steps, e, 2, 4)),
            "contact": jnp.zeros((self.eval_steps, e, 2), bool),
            "alive": jnp.zeros((self.eval_steps, e), bool),
        } if record else {}  # fmt: skip

        def cond(carry):
            _, _, _, _, _, alive, t, _ = carry
            return (t < self.eval_steps) & jnp.any(alive)

        def body(carry):
            env_state, ret, discounted, length, deviation, alive, t, trace = carry
            pairs = self.learner.representation.sample_pairs(buffer, jax.random.fold_in(key, t), e)
            env_state = self.eval_env.step(env_state, self.learner.policy(learner_state, env_state.obs, pairs))
            reward = jnp.where(alive, env_state.reward, 0.0)
            ret, length = ret + reward, length + alive
            discounted = discounted + self.config.agent.gamma ** t.astype(jnp.float32) * reward
            deviation = deviation + jnp.where(alive, env_state.metrics.get("gait_deviation", zeros), 0.0)
            alive = alive & (env_state.done == 0) & jnp.isfinite(env_state.reward)
            if record:
                gait = jax.vmap(self.base_env.gait_record)(env_state)
                now = {"angles": gait["angles"], "contact": gait["contact"], "alive": alive}
                trace = {k: trace[k].at[t].set(now[k].astype(trace[k].dtype)) for k in trace}
            return env_state, ret, discounted, length, deviation, alive, t + 1, trace

        first_pairs = self.learner.representation.sample_pairs(buffer, jax.random.fold_in(key, 0), e)  # as step 0's
        first_action = self.learner.policy(learner_state, env_state.obs, first_pairs)
        q_first = jnp.mean(self.learner.q_values(learner_state, env_state.obs, first_action, first_pairs), axis=0)
        carry = (env_state, zeros, zeros, zeros, zeros, jnp.ones((e,), bool), jnp.zeros((), jnp.int32), trace)
        _, ret, discounted, length, deviation, _, _, trace = jax.lax.while_loop(cond, body, carry)
        return {
            "eval/q_first": jnp.mean(q_first),
            "eval/discounted_return": jnp.mean(discounted),
            "eval/q_overestimation": jnp.mean(q_first - discounted),
            "eval/episode_return": jnp.mean(ret),
            "eval/episode_length": jnp.mean(length),
            "eval/returns": ret,
            # the episodes that ran the whole evaluation, and the RMSE (SD) from the normative joint
            # curves over every step alive (the env's metrics["gait_deviation"]; 0 on other envs)
            "eval/walked": jnp.mean(length >= self.eval_steps),
            "eval/gait_rmse_sd": jnp.sqrt(jnp.sum(deviation) / jnp.maximum(jnp.sum(length), 1.0)),
            **{f"eval/trace_{k}": v for k, v in trace.items()},
        }

    # ----- the public steps --------------------------------------------------------------------
    def init(self) -> TrainState:
        """The initial state of every seed (placed on the mesh)."""
        init = self._init_program() if self.mesh.size == 1 else self._init
        return init(self.seed_keys(), self._draw_starts(0))

    def starts(self, env_steps: int) -> State:
        """Every seed's restart states for the chunk from ``env_steps`` transitions per seed."""
        return self._draw_starts(env_steps + 1)

    def _draw_starts(self, salt: int) -> State:
        """Every seed's env states drawn with ``salt`` (0: the initial states; env steps + 1: a chunk's restarts)."""
        draw = self._starts_program() if self.mesh.size == 1 else self._starts
        return draw(self.seed_keys(), np.int32(salt))

    def prepare_chunk(self) -> None:
        """Build the chunk program (load or trace it, then compile) in a background thread, so that it
        overlaps building the initial state; ``chunk`` waits for it. One device only (a no-op else)."""
        if self.mesh.size == 1 and self._compiled_chunk is None and self._chunk_build is None:
            self.abstract_state()  # the init program first, on this thread: the chunk's arguments' shapes
            self._chunk_build = future = concurrent.futures.Future()

            def build():  # a daemon thread: a process with nothing left to train does not wait for it
                try:
                    future.set_result(self._build_chunk())
                except BaseException as error:  # raised again by ``chunk``
                    future.set_exception(error)

            threading.Thread(target=build, name="chunk-program", daemon=True).start()

    def _build_chunk(self) -> tuple[Callable, float]:
        start = time.perf_counter()
        fn = self._over_seeds(self._chunk_one, (0, 0, None, None, None))
        example = (self.abstract_state(), self.abstract_starts(), np.int32(0), np.int32(0), np.float32(1))
        program = self._program("train_chunk", fn, example, donate_argnums=(0,))
        return program.compiled(), time.perf_counter() - start

    def chunk_hlo(self) -> str:
        """The compiled chunk program's optimised HLO text (to inspect it: buffer copies, fusions)."""
        if self.mesh.size == 1:
            if "train_chunk" not in self._cached or self._cached["train_chunk"].executable is None:
                self._build_chunk()
            return self._cached["train_chunk"].executable.as_text()
        example = (self.abstract_state(), self.abstract_starts(), np.int32(0), np.int32(0), np.float32(1))
        return self._chunk.lower(*example).compile().as_text()

    def chunk(self, state: TrainState, env_steps: int, updates_from: int = 0) -> tuple[TrainState, dict]:
        """One compiled chunk from ``env_steps`` transitions per seed; consumes ``state`` (donated).
        No updates before ``updates_from`` transitions (nor during the warm-up)."""
        args = (np.int32(env_steps), np.int32(updates_from), np.float32(assist_scale(self.config, env_steps)))
        if self._compiled_chunk is None:
            start = time.perf_counter()
            if self.mesh.size == 1:  # ``compile_s``: the build's own time (it may have overlapped other work)
                build = self._chunk_build.result() if self._chunk_build is not None else self._build_chunk()
                self._compiled_chunk, self.compile_s = build
            else:
                self._compiled_chunk = self._chunk.lower(state, self.abstract_starts(), *args).compile()
                self.compile_s = time.perf_counter() - start
            self.compile_wait_s = time.perf_counter() - start  # what this call spent on it (not the chunk)
        return self._compiled_chunk(state, self.starts(env_steps), *args)

    def evaluate(self, state: TrainState) -> dict[str, np.ndarray]:
        """Deterministic evaluation of every seed's policy on fixed episodes (the same each call)."""
        if self.config.train.eval_envs == 0:
            return {}
        keys = jax.vmap(lambda k: jax.random.fold_in(k, 1))(self.seed_keys())
        if self.mesh.size == 1:
            abstract = self.abstract_state()
            example = (abstract.learner, abstract.buffer, keys)
            evaluate = self._program("train_evaluate", self._over_seeds(self._evaluate_one), example)
            out = jax.device_get(evaluate(state.learner, state.buffer, keys))
        else:
            out = jax.device_get(self._evaluate(state.learner, state.buffer, keys))
        if self.gait_norm is not None:
            trace = [out.pop(f"eval/trace_{k}") for k in ("angles", "contact", "alive")]
            out["eval/gait_cycle_rmse_sd"] = self.cycle_rmse(*trace)
        return out

    def cycle_rmse(self, angles: np.ndarray, contact: np.ndarray, alive: np.ndarray) -> np.ndarray:
        """Per seed, ``gait.cycle_rmse_sd`` of an evaluation's trace ([seeds, T, B, ...]) over the joints
        the leg model moves: the score of ``train.best_by: gait`` (NaN: no complete cycle)."""
        joints = gait.moved_joints(self.config.env.model)
        dt = self.base_env.dt
        return np.array([gait.cycle_rmse_sd(a, c, v, dt, self.gait_norm, joints)
                         for a, c, v in zip(angles, contact, alive, strict=True)])  # fmt: skip

    def policy(self) -> Callable[..., jax.Array]:
        """The deterministic policy ``(learner_state, obs, pairs=None) -> action`` of one seed."""
        return self.learner.policy


# what moves as a run trains (issue 32's diagnostics), also listed per seed in a multi-seed run, so
# that one seed's collapse shows in its own figures, not in the mean over the seeds
PER_SEED_DIAGNOSTICS = (
    "learner/q_mean", "learner/actor_step", "learner/actor_grad_norm", "learner/critic_grad_norm",
    "learner/actor_input_rms", "residual/abs_mean", "param_noise/sigma", "eval/q_first", "eval/discounted_return",
    "eval/q_overestimation",
)  # fmt: skip


def _summary(metrics: dict[str, np.ndarray]) -> dict[str, Any]:
    """Per-seed arrays -> floats (mean over seeds) plus the per-seed lists of the returns and the
    evaluation's gait (the cycle RMSE: mean over the seeds that have one, None per seed without),
    and with more than one seed of ``PER_SEED_DIAGNOSTICS``."""
    out: dict[str, Any] = {}
    for k, v in metrics.items():
        v = np.asarray(v, dtype=np.float64)
        if k == "eval/returns":
            continue
        if k == "eval/gait_cycle_rmse_sd":  # NaN for a seed without a complete gait cycle
            out[k] = float(np.nanmean(v)) if np.isfinite(v).any() else None
            out[k + "_per_seed"] = [float(x) if np.isfinite(x) else None for x in v]
            continue
        out[k] = float(v.mean())
        per_seed = k in PER_SEED_DIAGNOSTICS and v.ndim > 0 and v.shape[0] > 1
        if per_seed or k in ("episode_return_mean", "eval/episode_return", "eval/walked", "eval/gait_rmse_sd"):
            out[k + "_per_seed"] = [float(x) for x in v.reshape(v.shape[0], -1).mean(axis=1)]
    if "episodes" in metrics:  # a seed none of whose episodes ended in the chunk has no mean return
        counts = np.asarray(metrics["episodes"]).reshape(len(out["episode_return_mean_per_seed"]), -1).sum(axis=1)
        out["episodes_per_seed"] = [float(c) for c in counts]
        out["episode_return_mean_per_seed"] = [
            r if c > 0 else None for r, c in zip(out["episode_return_mean_per_seed"], counts, strict=True)
        ]
    return out


def format_progress(record: dict[str, Any]) -> str:
    parts = [f"steps {record['env_steps']:>9,}", f"episodes {int(record['episodes_total']):>6}"]
    if record.get("episodes", 0) > 0:
        parts.append(f"return {record['episode_return_mean']:9.2f}")
    if "eval/episode_return" in record:
        parts.append(f"eval {record['eval/episode_return']:9.2f}")
    if record.get("eval/gait_cycle_rmse_sd") is not None:
        parts.append(f"gait {record['eval/gait_cycle_rmse_sd']:.2f} SD")
    if record.get("updates", 0) > 0:
        parts.append(f"critic {record['learner/critic_loss']:.3g}")
    if ASSIST_SCALE in record:
        parts.append(f"wheels x {record['assist_scale']:.3g}")
    parts.append(f"{record['sps']:,.0f} steps/s")
    if record.get("eta_lower_bound"):
        parts.append(f"ETA > {record['eta_s'] / 60:.1f} min (updates not yet timed)")
    else:
        parts.append(f"ETA {record['eta_s'] / 60:.1f} min")
    return " | ".join(parts)


def describe_updates(config: Config) -> str:
    """The replay ratio as the run applies it, and the updates it gives over the run."""
    t = config.train
    per_update, every = t.update_schedule
    start = update_start(config)
    steps = max(0, num_chunks(config) * t.steps_per_chunk - math.ceil(start / t.num_envs))
    total = per_update * (steps // every)
    schedule = f"{per_update} per batched step" if every == 1 else f"1 every {every} batched steps"
    return (
        f"replay ratio: {t.replay_ratio:g} updates per transition ({schedule} of {t.num_envs} envs); "
        f"about {total:,} updates per seed over the run, none in the first {start:,} transitions"
    )


def chunk_updates(config: Config, chunk: int) -> float:
    """Learner updates per seed in chunk ``chunk`` (0-based) of the run's schedule (the ETA's work)."""
    t = config.train
    per_update, every = t.update_schedule
    first_step = math.ceil(update_start(config) / t.num_envs)  # the first batched step that updates
    begin, end = chunk * t.steps_per_chunk, (chunk + 1) * t.steps_per_chunk
    return per_update * max(0, end - max(begin, first_step)) / every


def update_start(config: Config) -> int:
    """Transitions before the first update: ``train.learning_starts`` (by default the end of the
    warm-up), and at least one minibatch."""
    t = config.train
    learning_starts = t.warmup_transitions if t.learning_starts < 0 else t.learning_starts
    return max(learning_starts, config.agent.batch_size)


def assist_scale(config: Config, env_steps: int) -> float:
    """The training wheels' scale in the chunk from ``env_steps`` transitions per seed: 1 until the
    updates start, then down to 0 over ``train.assist_anneal_transitions`` (0: 1 throughout)."""
    span = config.train.assist_anneal_transitions
    return 1.0 if span == 0 else float(np.clip(1.0 - (env_steps - update_start(config)) / span, 0.0, 1.0))


def num_chunks(config: Config) -> int:
    """Chunks a run of ``train.total_env_steps`` takes (the last one may go past it)."""
    return math.ceil(config.train.total_env_steps / config.train.transitions_per_chunk)


def train(
    config: Config,
    progress: Callable[[dict[str, Any]], None] | None = None,
    log: Callable[[str], None] | None = None,
    *,
    start: Callable[[Trainer], tuple[TrainState, Position]] | None = None,
    after_chunk: Callable[[Trainer, TrainState, dict[str, Any], Position, bool], bool] | None = None,
    revise: Callable[[Trainer, TrainState, dict[str, Any]], TrainState] | None = None,
) -> TrainResult:
    """Run ``config`` to ``train.total_env_steps`` transitions per seed; returns the final state and
    one record per chunk (env steps, wall time, returns, reward terms, losses, SPS, eval).

    ``start(trainer)`` gives the state and position to continue from (a checkpoint); default: a
    fresh ``trainer.init()``. ``after_chunk(trainer, state, record, position, last)`` runs after
    every chunk (checkpoints, files) and returns True to stop the run there; ``revise(trainer,
    state, record)`` before it may change the state to go on from (``train.rollback_drop``)."""
    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    train_cfg = config.train
    trainer = Trainer(config)
    gib = trainer.buffer_bytes() / 2**30
    log(
        f"replay buffer: {train_cfg.num_seeds} x {train_cfg.buffer_capacity:,} transitions, "
        f"obs in {train_cfg.buffer_obs_dtype}: {gib:.2f} GiB"
    )
    _check_host_memory(trainer.buffer_bytes())
    log(describe_updates(config))
    watchdog = Watchdog(train_cfg.watchdog_s).start()
    try:  # the set-up has its own watchdog beat: the first chunk's starts in run_chunks
        watchdog.beat("initialising the envs, networks and replay buffer")
        trainer.prepare_chunk()  # the chunk program builds while the initial state does
        state, position = start(trainer) if start is not None else (trainer.init(), Position())
    finally:
        watchdog.stop()
    first = position.chunk

    def chunk(state: TrainState, position: Position) -> Chunk:
        state, metrics = trainer.chunk(state, position.env_steps, position.updates_from)
        record = _summary(jax.device_get(metrics))
        if record["episodes"] == 0:  # no episode ended in this chunk: no mean to report
            record["episode_return_mean"] = record["episode_length_mean"] = None
        compiled = position.chunk == first
        return Chunk(state, record, train_cfg.transitions_per_chunk, record["episodes"],
                     train_cfg.transitions_per_chunk * train_cfg.num_seeds,
                     trainer.compile_s if compiled else 0.0, trainer.compile_wait_s if compiled else 0.0)  # fmt: skip

    def evaluate(state: TrainState, chunk_index: int, last: bool) -> dict[str, Any] | None:
        every = train_cfg.eval_every_chunks
        if train_cfg.eval_envs and (last or (every and chunk_index % every == 0)):
            return _summary(trainer.evaluate(state))
        return None

    return run_chunks(
        config, state, position, num_chunks(config), chunk,
        compiling=f"training chunk ({train_cfg.steps_per_chunk} steps x {train_cfg.num_envs} envs x "
                  f"{train_cfg.num_seeds} seeds)",
        log=log, progress=progress or (lambda r: log(format_progress(r))), evaluate=evaluate,
        after_chunk=None if after_chunk is None else (lambda s, r, p, last: after_chunk(trainer, s, r, p, last)),
        revise=None if revise is None else (lambda s, r: revise(trainer, s, r)),
        result=TrainResult(None, [], trainer), chunk_work=lambda i: chunk_updates(config, i),
    )  # fmt: skip


def _check_host_memory(nbytes: int) -> None:
    """Fail early (not halfway through an allocation) when CPU replay buffers cannot fit in RAM."""
    if jax.default_backend() != "cpu":
        return
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError):
        return
    if nbytes > 0.9 * total:
        raise MemoryError(
            f"the replay buffers need {nbytes / 2**30:.1f} GiB but this machine has {total / 2**30:.1f} GiB: "
            "lower train.buffer_capacity or train.num_seeds, or keep train.buffer_obs_dtype=float16"
        )


# ----- a run -------------------------------------------------------------------------------------
def train_run(config: Config, run: RunDir, resume_step: int | None, stop: StopRequest) -> TrainResult:
    """An SD3-family run in run directory ``run`` (``atsd3_jax.training.run``): ``train`` with its
    checkpoints (every ``train.checkpoint_every_chunks``, with the replay buffer where
    ``train.checkpoint_buffer``), its metrics and, with ``train.keep_best``, its best policies."""
    train_cfg = config.train
    _describe_run(config, run)
    checkpoints = Checkpoints(run.checkpoint_dir, train_cfg.keep_checkpoints)
    schedule = CheckpointSchedule(config, checkpoints, stop, run.log)
    best = BestPolicies(run, config) if train_cfg.keep_best else None

    def start(trainer: Trainer) -> tuple[TrainState, Position]:
        if resume_step is None:
            return trainer.init(), Position()
        meta, position = resume_position(checkpoints, resume_step, config)
        with_buffer = "buffer" in meta["items"]
        restored = checkpoints.restore(resume_step, abstract_items(trainer, with_buffer), fillable=zero_fillable)
        buffer = restored["buffer"] if with_buffer else trainer.empty_buffer()
        if not with_buffer:  # refill before updating again
            position.updates_from = position.env_steps + min(trainer.update_start, train_cfg.buffer_capacity)
        run.log(
            f"resumed from checkpoint {resume_step} ({position.env_steps:,} env steps"
            + (", replay buffer restored)" if with_buffer else "; no replay buffer saved: refilled before updating)")
        )
        return restored["state"].replace(buffer=buffer), position

    def after_chunk(trainer: Trainer, state: TrainState, record: dict[str, Any], position: Position, last: bool):
        run.append_metrics(record, train_cfg.tensorboard)
        if best is not None and "eval/episode_return_per_seed" in record:
            best.update(trainer, state, record, position, run.log)
        if schedule.due(position.chunk, last):
            schedule.save(position, state_items(trainer, state, train_cfg.checkpoint_buffer), record["wall_s"])
        return stop.signal_name is not None

    try:
        rollback = functools.partial(best.rollback, log=run.log) if best and train_cfg.rollback_drop > 0 else None
        return train(config, progress=lambda r: run.log(format_progress(r)), log=run.log, start=start,
                     after_chunk=after_chunk, revise=rollback)  # fmt: skip
    finally:
        checkpoints.close()
        if best is not None:
            best.close()


def _describe_run(config: Config, run: RunDir) -> None:
    t = config.train
    buffer = "with the replay buffer" if t.checkpoint_buffer else "without the replay buffer (resume refills it)"
    every = t.checkpoint_every_chunks
    saves = f"checkpoints every {every} chunks and at the end" if every else "a checkpoint at the end"
    run.log(
        f"{config.agent.variant} on {config.env_name}: {num_chunks(config)} chunks of {t.transitions_per_chunk:,} "
        f"transitions ({t.num_envs} envs x {t.steps_per_chunk} steps) x {t.num_seeds} seed(s); "
        f"{saves}, keeping {t.keep_checkpoints}, {buffer}"
    )

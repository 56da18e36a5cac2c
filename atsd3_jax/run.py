"""Training runs on disk: the run directory, checkpoints and resume, signals, and ``load_policy``.

A run directory holds ``config.yaml`` and ``config.json`` (the resolved config), ``metrics.jsonl``
(one JSON object per chunk), ``console.log`` (everything printed), ``checkpoints/`` (orbax, see
``atsd3_jax.checkpoint``) and, with ``train.tensorboard``, ``tensorboard/``.

``start_run(config, run_dir)`` trains a new run, ``resume_run(run_dir, overrides)`` continues the
last checkpoint with the saved config (only ``config.RESUME_KEYS`` may change), and
``load_policy(run_dir)`` gives the trained deterministic policy (a shipped record's
``policy.msgpack.gz`` where it has no checkpoints: ``atsd3_jax.agents.sd3.checkpoint``). SIGINT and SIGTERM finish the
chunk in flight, save a checkpoint and end the run (a second SIGINT aborts at once).

With ``train.keep_best`` an off-policy run also keeps ``best/``: one checkpoint (without the
replay buffer) holding, per seed, the state at the in-training evaluation with the highest return
so far; ``load_policy(run_dir, checkpoint="best")`` loads it. Its meta gives each seed's return and
chunk. After a resume the best may come from a stretch of training that was redone.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from atsd3_jax import config as config_lib
from atsd3_jax import replay_buffer as rb
from atsd3_jax import sharding
from atsd3_jax.agents.sd3 import checkpoint as sd3_checkpoint
from atsd3_jax.checkpoint import CheckpointError, Checkpoints, abstract_like
from atsd3_jax.config import Config
from atsd3_jax.controller import whole_controller
from atsd3_jax.policy import Policy
from atsd3_jax.run_dir import CHECKPOINT_FORMAT, RunDir, RunError, StopRequest, check_same_config, resume_config

__all__ = [
    "Policy",
    "RunDir",
    "RunError",
    "load_policy",
    "restore_policy_items",
    "resume_config",
    "resume_run",
    "start_run",
]

POLICY_POOL = 1024  # transitions per seed kept with each checkpoint for acting with attention
BEST = "best"  # load_policy's checkpoint name, and the run's directory, of the best policies (train.keep_best)


# ----- the off-policy (SD3-family) runs ----------------------------------------------------------
def _state_items(trainer, state, save_buffer: bool) -> dict[str, Any]:
    items = {"state": state.replace(buffer=None), "buffer": state.buffer if save_buffer else None}
    if trainer.config.agent.attention:
        items["policy_pool"] = _policy_pool(trainer, state.buffer)
    return items


def _policy_pool(trainer, buffer):
    """Per seed, POLICY_POOL transitions drawn from the buffer: what ``load_policy`` samples its
    attention pairs from when the buffer itself is not loaded."""
    keys = jax.vmap(lambda k: jax.random.fold_in(k, 3))(trainer.seed_keys())
    return _pool_sampler(trainer.config.train.buffer_capacity)(buffer, keys)


@functools.cache
def _pool_sampler(capacity: int):
    """The jitted, seed-vmapped pool draw (built once per buffer capacity, not per checkpoint)."""
    size = min(POLICY_POOL, capacity)

    def one(buffer, key):
        data = rb.sample(buffer, key, size)
        count = jnp.minimum(buffer.size, size).astype(jnp.int32)
        return rb.ReplayBufferState(data, jnp.zeros((), jnp.int32), count)

    return jax.jit(jax.vmap(one))


def _env_metric(path: str) -> bool:
    """Whether a training state's leaf is one of the env's per-step metrics, which every step
    overwrites: a checkpoint from before a metric was added restores with it zero."""
    return ".env_state.metrics[" in path


def _abstract_items(trainer, with_buffer: bool) -> dict[str, Any]:
    full = trainer.abstract_state()
    shardings = trainer.state_shardings()
    targets = {"state": abstract_like(full.replace(buffer=None), shardings.replace(buffer=None))}
    if with_buffer:
        targets["buffer"] = abstract_like(full.buffer, shardings.buffer)
    return targets


def _checkpoint_meta(config: Config, position, wall_s: float, **extra) -> dict[str, Any]:
    return {
        "format": CHECKPOINT_FORMAT,
        "algorithm": config.agent.algorithm,
        "position": {**dataclasses.asdict(position), "wall_s": wall_s},
        "config": config_lib.to_dict(config),
        **extra,
    }


def _inf_for_none(values) -> np.ndarray:
    """Per-seed cycle RMSEs as logged (None: no complete gait cycle) -> floats, inf for None."""
    return np.array([np.inf if x is None else x for x in values], np.float64)


class BestPolicies:
    """``train.keep_best``: per seed, the state at the best in-training evaluation so far
    (``train.best_by``: the highest return, or the most episodes walking the whole evaluation and
    then the lowest RMSE (SD) of the mean gait cycle over the joints the leg moves, as ``atsd3
    evaluate`` measures it), saved as the one checkpoint of ``<run>/best`` (seeds that did not
    improve keep their earlier state). Continues from what ``best/`` holds on a resume."""

    def __init__(self, run: RunDir, config: Config):
        self.config = config
        self.checkpoints = Checkpoints(run.path / BEST, keep=1)
        self.held: dict[str, Any] | None = None  # the saved items, once in memory
        step = self.checkpoints.latest()
        seeds = config.train.num_seeds
        meta = self.checkpoints.meta(step) if step is not None else {}
        if step is not None:
            check_same_config(self.checkpoints, step, meta, config)
        self.returns = np.asarray(meta.get("best_return_per_seed", [-np.inf] * seeds), np.float64)
        self.walked = np.asarray(meta.get("best_walked_per_seed", [-np.inf] * seeds), np.float64)
        self.gait_rmse = _inf_for_none(meta.get("best_gait_cycle_rmse_sd_per_seed", [None] * seeds))
        self.chunks: list[int | None] = list(meta.get("best_chunk_per_seed", [None] * seeds))

    def improved(self, record: dict[str, Any]) -> np.ndarray:
        """The seeds whose evaluation in ``record`` beats their best so far (``train.best_by``)."""
        returns = np.asarray(record["eval/episode_return_per_seed"], np.float64)
        if self.config.train.best_by == "return":
            return returns > self.returns
        walked = np.asarray(record["eval/walked_per_seed"], np.float64)
        rmse = _inf_for_none(record["eval/gait_cycle_rmse_sd_per_seed"])
        return (walked > self.walked) | ((walked == self.walked) & (rmse < self.gait_rmse))

    def update(self, trainer, state, record: dict[str, Any], position, log: Callable[[str], None]) -> None:
        """Save the seeds whose evaluation in ``record`` beats their best so far."""
        improved = self.improved(record)
        if not improved.any():
            return
        items = jax.device_get({k: v for k, v in _state_items(trainer, state, False).items() if v is not None})
        if not improved.all():
            held = self.held
            if held is None:  # resumed: the earlier best seeds are on disk
                held = jax.device_get(restore_policy_items(self.config, self.checkpoints, self.checkpoints.latest(),
                                                           trainer))  # fmt: skip

            def merge(new, old):
                return np.where(improved.reshape((-1,) + (1,) * (np.ndim(new) - 1)), new, old)

            items = jax.tree.map(merge, items, held)
        returns = np.asarray(record["eval/episode_return_per_seed"], np.float64)
        self.returns = np.where(improved, returns, self.returns)
        best = {"best_return_per_seed": self.returns.tolist()}
        if self.config.train.best_by == "gait":
            self.walked = np.where(improved, record["eval/walked_per_seed"], self.walked)
            rmse = _inf_for_none(record["eval/gait_cycle_rmse_sd_per_seed"])
            self.gait_rmse = np.where(improved, rmse, self.gait_rmse)
            held = [x if np.isfinite(x) else None for x in self.gait_rmse]
            best.update(best_walked_per_seed=self.walked.tolist(), best_gait_cycle_rmse_sd_per_seed=held)
        self.chunks = [position.chunk if up else c for up, c in zip(improved, self.chunks, strict=True)]
        meta = _checkpoint_meta(self.config, position, record["wall_s"], **best, best_chunk_per_seed=self.chunks)
        self.checkpoints.save(position.chunk, items, meta)
        self.held = items
        if self.config.train.best_by == "return":
            seeds = ", ".join(f"{s} ({returns[s]:.2f})" for s in np.flatnonzero(improved))
            log(f"best evaluation return so far at chunk {position.chunk} for seed(s) {seeds}: saved to {BEST}/")
        else:
            seeds = ", ".join(f"{s} (walked {self.walked[s]:.2f}, gait RMSE {self.gait_rmse[s]:.3f} SD)"
                              for s in np.flatnonzero(improved))  # fmt: skip
            log(f"best evaluation gait so far at chunk {position.chunk} for seed(s) {seeds}: saved to {BEST}/")

    def close(self) -> None:
        self.checkpoints.close()


def _train_off_policy(config: Config, run: RunDir, resume_step: int | None, stop: StopRequest):
    from atsd3_jax.train import Position, train

    train_cfg = config.train
    checkpoints = Checkpoints(run.checkpoint_dir, train_cfg.keep_checkpoints)
    best = BestPolicies(run, config) if train_cfg.keep_best else None

    def start(trainer):
        if resume_step is None:
            return trainer.init(), Position()
        meta = checkpoints.meta(resume_step)
        check_same_config(checkpoints, resume_step, meta, config)
        with_buffer = "buffer" in meta["items"]
        restored = checkpoints.restore(resume_step, _abstract_items(trainer, with_buffer), fillable=_env_metric)
        buffer = restored["buffer"] if with_buffer else trainer.empty_buffer()
        position = Position(**meta["position"])
        if not with_buffer:  # refill before updating again
            position.updates_from = position.env_steps + min(trainer.update_start, train_cfg.buffer_capacity)
        run.log(
            f"resumed from checkpoint {resume_step} ({position.env_steps:,} env steps"
            + (", replay buffer restored)" if with_buffer else "; no replay buffer saved: refilled before updating)")
        )
        return restored["state"].replace(buffer=buffer), position

    every = train_cfg.checkpoint_every_chunks

    def after_chunk(trainer, state, record, position, last):
        run.append_metrics(record, train_cfg.tensorboard)
        if best is not None and "eval/episode_return_per_seed" in record:
            best.update(trainer, state, record, position, run.log)
        due = last or stop.signal_name is not None or (every and position.chunk % every == 0)
        if due:
            meta = _checkpoint_meta(config, position, record["wall_s"])
            t0 = time.perf_counter()
            path = checkpoints.save(position.chunk, _state_items(trainer, state, train_cfg.checkpoint_buffer), meta)
            run.log(f"checkpoint {path.name} saved in {time.perf_counter() - t0:.1f} s")
        return stop.signal_name is not None

    from atsd3_jax.train import format_progress

    try:
        return train(
            config, progress=lambda r: run.log(format_progress(r)), log=run.log, start=start, after_chunk=after_chunk
        )
    finally:
        checkpoints.close()
        if best is not None:
            best.close()


# ----- entry points ------------------------------------------------------------------------------
def _describe_start(config: Config, run: RunDir) -> None:
    t = config.train
    run.log(f"run directory: {run.path}")
    if config.agent.algorithm in config_lib.OFF_POLICY:
        from atsd3_jax.train import num_chunks

        per = t.transitions_per_chunk
        buffer = "with the replay buffer" if t.checkpoint_buffer else "without the replay buffer (resume refills it)"
        every = t.checkpoint_every_chunks
        saves = f"checkpoints every {every} chunks and at the end" if every else "a checkpoint at the end"
        run.log(
            f"{config.agent.variant} on {config.env_name}: {num_chunks(config)} chunks of {per:,} transitions "
            f"({t.num_envs} envs x {t.steps_per_chunk} steps) x {t.num_seeds} seed(s); "
            f"{saves}, keeping {t.keep_checkpoints}, {buffer}"
        )


def _execute(config: Config, run: RunDir, resume_step: int | None):
    stop = StopRequest(run.log)
    _describe_start(config, run)
    with stop.installed():
        if config.agent.algorithm == "ppo":
            from atsd3_jax import ppo

            result = ppo.train_run(config, run, resume_step, stop)
        elif config.agent.algorithm == "cmaes":
            from atsd3_jax import es

            result = es.train_run(config, run, resume_step, stop)
        else:
            result = _train_off_policy(config, run, resume_step, stop)
    run.close()
    if stop.signal_name:
        run.log(f"stopped by {stop.signal_name}; continue with `atsd3 train --resume {run.path}`")
    return result, stop.exit_code


def start_run(config: Config, run_dir: str | Path):
    """Train ``config`` in a new run directory. Returns (TrainResult, exit code: 0, or 128 + signal)."""
    run = RunDir.create(run_dir, config)
    return _execute(config, run, None)


def resume_run(run_dir: str | Path, overrides: dict[str, Any] | None = None):
    """Continue a run from its last checkpoint (extend it by raising ``train.total_env_steps``)."""
    config = resume_config(run_dir, overrides)
    run = RunDir.open(run_dir)
    step = None
    if run.checkpoint_dir.is_dir():
        checkpoints = Checkpoints(run.checkpoint_dir, config.train.keep_checkpoints, create=False)
        step = checkpoints.latest()
        checkpoints.close()
    if step is None:
        raise CheckpointError(
            f"run {str(run.path)!r} has no complete checkpoint to resume from (start it again in a new --run-dir)"
        )
    moved = run.rewind_metrics(step)
    if moved:
        run.log(f"{moved} metrics line(s) after checkpoint {step} moved to metrics.rewound.jsonl (work redone)")
    if overrides:
        run.write_config(config)
        run.log("resumed with " + ", ".join(f"{k}={v!r}" for k, v in overrides.items()))
    return _execute(config, run, step)


def load_policy(run_dir: str | Path, seed: int = 0, checkpoint: int | str | None = None, whole: bool = True) -> Policy:
    """The deterministic policy of seed ``seed`` at the last (or the given) checkpoint of a run;
    ``checkpoint="best"``: the seed's best in-training evaluation (``train.keep_best``).

    ``whole`` (default): the run's whole controller on its bare env, the reflex base and the action
    repeat folded in (``atsd3_jax.controller``; a stateful policy for a residual run); False: the
    learned policy alone, acting in the env it trained in (``atsd3_jax.residual.policy_env``)."""
    policy = _load_learned(run_dir, seed, checkpoint)
    return whole_controller(policy) if whole else policy


def _load_learned(run_dir: str | Path, seed: int, checkpoint: int | str | None) -> Policy:
    run = RunDir.open(run_dir)
    config = run.read_config()
    shipped = run.path / sd3_checkpoint.POLICY_FILE
    if checkpoint is None and shipped.is_file() and not run.checkpoint_dir.is_dir():  # a shipped record
        if not 0 <= seed < config.train.num_seeds:
            raise ValueError(f"seed {seed} is not in this run (train.num_seeds = {config.train.num_seeds})")
        return sd3_checkpoint.load_policy(config, shipped, seed)
    if checkpoint == BEST:
        if not (run.path / BEST).is_dir():
            raise CheckpointError(f"run {str(run.path)!r} kept no best policy (train it with train.keep_best=true)")
        checkpoints = Checkpoints(run.path / BEST, create=False)
        checkpoint = checkpoints.latest()
    elif checkpoint is None or isinstance(checkpoint, int):
        checkpoints = Checkpoints(run.checkpoint_dir, create=False)
    else:
        raise ValueError(f"checkpoint {checkpoint!r}: a checkpoint number, {BEST!r} or None (the last)")
    try:
        step = checkpoints.latest() if checkpoint is None else checkpoint
        if step is None or step not in checkpoints.steps():
            raise CheckpointError(f"run {str(run.path)!r} has no checkpoint {step if step is not None else ''}".strip())
        if not 0 <= seed < config.train.num_seeds:
            raise ValueError(f"seed {seed} is not in this run (train.num_seeds = {config.train.num_seeds})")
        meta = checkpoints.meta(step)
        check_same_config(checkpoints, step, meta, config)
        if config.agent.algorithm == "ppo":
            from atsd3_jax import ppo

            return ppo.load_policy(config, checkpoints, step)
        if config.agent.algorithm == "cmaes":
            from atsd3_jax import es

            return es.load_policy(config, checkpoints, step)
        return _load_off_policy(config, checkpoints, step, seed)
    finally:
        checkpoints.close()


def restore_policy_items(config: Config, checkpoints: Checkpoints, step: int, trainer=None) -> dict[str, Any]:
    """An off-policy checkpoint's items less the replay buffer: the training state and, with
    attention, the policy pool (what a policy needs, and what ``--resume`` continues from)."""
    from atsd3_jax.train import Trainer

    trainer = Trainer(config) if trainer is None else trainer
    targets = _abstract_items(trainer, with_buffer=False)
    if config.agent.attention:
        abstract_buffer = trainer.abstract_state().buffer
        pool = jax.eval_shape(lambda b: _policy_pool(trainer, b), abstract_buffer)
        rep = sharding.replicated(trainer.mesh)
        targets["policy_pool"] = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=rep), pool)
    return checkpoints.restore(step, targets, fillable=_env_metric)


def _load_off_policy(config: Config, checkpoints: Checkpoints, step: int, seed: int) -> Policy:
    from atsd3_jax.train import Trainer

    trainer = Trainer(config)
    restored = restore_policy_items(config, checkpoints, step, trainer)
    learner_state, pool = jax.tree.map(lambda x: np.asarray(x)[seed], (restored["state"].learner,
                                                                        restored.get("policy_pool")))  # fmt: skip
    return sd3_checkpoint.acting_policy(config, trainer.learner, learner_state, pool)

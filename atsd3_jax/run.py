"""Training runs on disk: the run directory, checkpoints and resume, signals, and ``load_policy``.

A run directory holds ``config.yaml`` and ``config.json`` (the resolved config), ``metrics.jsonl``
(one JSON object per chunk), ``console.log`` (everything printed), ``checkpoints/`` (orbax, see
``atsd3_jax.checkpoint``) and, with ``train.tensorboard``, ``tensorboard/``.

``start_run(config, run_dir)`` trains a new run, ``resume_run(run_dir, overrides)`` continues the
last checkpoint with the saved config (only ``config.RESUME_KEYS`` may change), and
``load_policy(run_dir)`` gives the trained deterministic policy. SIGINT and SIGTERM finish the
chunk in flight, save a checkpoint and end the run (a second SIGINT aborts at once).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import signal
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import yaml

from atsd3_jax import config as config_lib
from atsd3_jax import replay_buffer as rb
from atsd3_jax import sharding
from atsd3_jax.checkpoint import CheckpointError, Checkpoints, abstract_like
from atsd3_jax.config import Config

POLICY_POOL = 1024  # transitions per seed kept with each checkpoint for acting with attention
CHECKPOINT_FORMAT = 1


class RunError(RuntimeError):
    """A run directory that cannot be used as asked (exists already, missing, refused override)."""


class RunDir:
    """The files of one run."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.config_yaml = self.path / "config.yaml"
        self.config_json = self.path / "config.json"
        self.metrics = self.path / "metrics.jsonl"
        self.console = self.path / "console.log"
        self.checkpoint_dir = self.path / "checkpoints"
        self.tensorboard_dir = self.path / "tensorboard"
        self._writer = None

    # ----- creation and config -----------------------------------------------------------------
    @classmethod
    def create(cls, path: str | Path, config: Config) -> RunDir:
        """A new run directory; refuses one that already holds files (nothing is overwritten)."""
        run = cls(path)
        if run.path.exists() and (not run.path.is_dir() or any(run.path.iterdir())):
            raise RunError(
                f"run directory {str(run.path)!r} already exists and is not empty: "
                f"continue it with `atsd3 train --resume {run.path}` or choose another --run-dir"
            )
        run.path.mkdir(parents=True, exist_ok=True)
        run.write_config(config)
        return run

    @classmethod
    def open(cls, path: str | Path) -> RunDir:
        run = cls(path)
        if not run.config_yaml.is_file():
            raise RunError(f"{str(run.path)!r} is not a run directory (no config.yaml in it)")
        return run

    def read_config(self) -> Config:
        try:
            values = yaml.safe_load(self.config_yaml.read_text())
            return config_lib.from_dict(values)
        except (KeyError, TypeError, ValueError, yaml.YAMLError) as error:
            raise RunError(f"{str(self.config_yaml)!r} does not hold a valid config: {error}") from None

    def write_config(self, config: Config) -> None:
        values = config_lib.to_dict(config)
        _write_atomic(self.config_yaml, yaml.safe_dump(values, sort_keys=False))
        _write_atomic(self.config_json, json.dumps(values, indent=1) + "\n")

    # ----- logs --------------------------------------------------------------------------------
    def log(self, message: str) -> None:
        """Print to stderr and append to console.log."""
        print(message, file=sys.stderr, flush=True)
        with self.console.open("a") as f:
            f.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')}  {message}\n")

    def append_metrics(self, record: dict[str, Any], use_tensorboard: bool = False) -> None:
        with self.metrics.open("a") as f:
            f.write(json.dumps(record, allow_nan=True) + "\n")
        if use_tensorboard:
            if self._writer is None:
                from tensorboardX import SummaryWriter

                self._writer = SummaryWriter(str(self.tensorboard_dir))
            for key, value in record.items():
                if isinstance(value, int | float) and key != "env_steps":
                    self._writer.add_scalar(key, value, record["env_steps"])
            self._writer.flush()

    def read_metrics(self) -> list[dict[str, Any]]:
        """The records of metrics.jsonl (a line cut short by a kill is skipped)."""
        if not self.metrics.is_file():
            return []
        out = []
        for line in self.metrics.read_text().splitlines():
            with contextlib.suppress(ValueError):
                out.append(json.loads(line))
        return out

    def rewind_metrics(self, chunk: int) -> int:
        """Keep the records up to ``chunk`` (the checkpoint resumed from); the later ones, from work
        lost with the process, move to metrics.rewound.jsonl. Returns how many moved."""
        if not self.metrics.is_file():
            return 0
        keep, moved = [], []
        for line in self.metrics.read_text().splitlines():
            try:
                record = json.loads(line)
                (keep if record.get("chunk", 0) <= chunk else moved).append(line)
            except ValueError:
                moved.append(line)
        if moved:
            with (self.path / "metrics.rewound.jsonl").open("a") as f:
                f.write("\n".join(moved) + "\n")
            _write_atomic(self.metrics, "".join(line + "\n" for line in keep))
        return len(moved)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)


# ----- signals -----------------------------------------------------------------------------------
class StopRequest:
    """SIGINT / SIGTERM set ``signal_name``; the loop checks it after each chunk. A second SIGINT
    raises KeyboardInterrupt at once."""

    def __init__(self, log: Callable[[str], None]):
        self.signal_name: str | None = None
        self._log = log

    def _handle(self, signum, frame):
        name = signal.Signals(signum).name
        if self.signal_name is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.signal_name = name
        self._log(
            f"{name}: finishing the chunk in flight, then saving a checkpoint and stopping"
            + (" (Ctrl-C again aborts without saving)" if signum == signal.SIGINT else "")
        )

    @contextlib.contextmanager
    def installed(self) -> Iterator[StopRequest]:
        previous = {s: signal.signal(s, self._handle) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield self
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)

    @property
    def exit_code(self) -> int:
        """128 + the signal's number, as shells report a process ended by it."""
        return 128 + int(signal.Signals[self.signal_name]) if self.signal_name else 0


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


def _abstract_items(trainer, with_buffer: bool) -> dict[str, Any]:
    full = trainer.abstract_state()
    shardings = trainer.state_shardings()
    targets = {"state": abstract_like(full.replace(buffer=None), shardings.replace(buffer=None))}
    if with_buffer:
        targets["buffer"] = abstract_like(full.buffer, shardings.buffer)
    return targets


def _check_same_config(checkpoints: Checkpoints, step: int, meta: dict[str, Any], config: Config) -> None:
    where = str(checkpoints.directory / str(step))
    if meta.get("format") != CHECKPOINT_FORMAT or "config" not in meta:
        raise CheckpointError(f"checkpoint {where!r} was not written by atsd3-jax")
    try:
        saved = config_lib.from_dict(meta["config"])
    except (KeyError, TypeError, ValueError) as error:
        raise CheckpointError(f"checkpoint {where!r} holds an unusable config: {error}") from None
    changed = {k: v for k, v in config_lib.differences(saved, config).items() if k not in config_lib.RESUME_KEYS}
    if changed:
        listed = "; ".join(f"{k}: {a!r} in the checkpoint, {b!r} here" for k, (a, b) in list(changed.items())[:6])
        raise CheckpointError(f"checkpoint {where!r} belongs to another config ({listed})")


def _train_off_policy(config: Config, run: RunDir, resume_step: int | None, stop: StopRequest):
    from atsd3_jax.train import Position, train

    train_cfg = config.train
    checkpoints = Checkpoints(run.checkpoint_dir, train_cfg.keep_checkpoints)

    def start(trainer):
        if resume_step is None:
            return trainer.init(), Position()
        meta = checkpoints.meta(resume_step)
        _check_same_config(checkpoints, resume_step, meta, config)
        with_buffer = "buffer" in meta["items"]
        restored = checkpoints.restore(resume_step, _abstract_items(trainer, with_buffer))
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
        due = last or stop.signal_name is not None or (every and position.chunk % every == 0)
        if due:
            meta = {
                "format": CHECKPOINT_FORMAT,
                "algorithm": config.agent.algorithm,
                "position": {**dataclasses.asdict(position), "wall_s": record["wall_s"]},
                "config": config_lib.to_dict(config),
            }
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


def resume_config(run_dir: str | Path, overrides: dict[str, Any] | None = None) -> Config:
    """The saved config of a run with the allowed ``overrides`` (``config.RESUME_KEYS``) applied."""
    run = RunDir.open(run_dir)
    refused = sorted(k for k in (overrides or {}) if k not in config_lib.RESUME_KEYS)
    if refused:
        raise RunError(
            f"--resume keeps the run's config; {', '.join(refused)} cannot change "
            f"(allowed: {', '.join(config_lib.RESUME_KEYS)})"
        )
    return config_lib.make_config(overrides, base=run.read_config())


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


# ----- the trained policy ------------------------------------------------------------------------
@dataclasses.dataclass
class Policy:
    """A trained deterministic policy: ``policy(obs)`` for obs [O] or [B, O] -> actions.

    With attention, ``pairs`` (from ``sample_pairs(key, batch)``) may be given; by default they are
    drawn from the checkpoint's pool with ``key`` (default: PRNGKey(0)). A stateful policy (the
    reflex controller of a CMA-ES run) has ``init_carry`` and ``step_fn`` instead of ``apply``: use
    ``carry = policy.initial_carry(B)`` at each reset, then ``carry, action = policy.step(carry, obs)``."""

    config: Config
    params: Any  # the learner state of one seed (PPO's (normalizer, policy, value); CMA-ES: reflex parameters)
    apply: Callable[..., jax.Array] | None  # jitted (params, obs [B, O], pairs) -> actions [B, A]
    pool: Any = None
    sampler: Callable[..., Any] | None = None
    init_carry: Callable[..., Any] | None = None  # (params, batch: int) -> the policy's state for B envs
    step_fn: Callable[..., Any] | None = None  # (params, carry, obs [B, O]) -> (carry, actions [B, A])

    @property
    def stateful(self) -> bool:
        return self.step_fn is not None

    def initial_carry(self, batch_size: int):
        """The policy's own state at an episode start, for ``batch_size`` envs (None if stateless)."""
        return self.init_carry(self.params, batch_size) if self.stateful else None

    def step(self, carry, obs) -> tuple[Any, jax.Array]:
        """One step of a stateful policy: obs [B, O] -> (new carry, actions [B, A])."""
        if not self.stateful:
            return carry, self(obs)
        return _jitted_step(self.step_fn)(self.params, carry, jnp.asarray(obs, jnp.float32))

    def sample_pairs(self, key: jax.Array, batch_size: int):
        return None if self.sampler is None else self.sampler(self.pool, key, batch_size)

    def __call__(self, obs, pairs=None, key: jax.Array | None = None) -> jax.Array:
        if self.stateful:
            raise TypeError("this policy keeps a state between steps: use policy.initial_carry(B) and policy.step")
        obs = jnp.asarray(obs, jnp.float32)
        single = obs.ndim == 1
        batch = obs[None] if single else obs
        if pairs is None and self.sampler is not None:
            pairs = self.sample_pairs(jax.random.PRNGKey(0) if key is None else key, batch.shape[0])
        action = self.apply(self.params, batch, pairs)
        return action[0] if single else action


@functools.cache
def _jitted_step(step_fn):
    return jax.jit(step_fn)


def load_policy(run_dir: str | Path, seed: int = 0, checkpoint: int | None = None) -> Policy:
    """The deterministic policy of seed ``seed`` at the last (or the given) checkpoint of a run."""
    run = RunDir.open(run_dir)
    config = run.read_config()
    checkpoints = Checkpoints(run.checkpoint_dir, create=False)
    try:
        step = checkpoints.latest() if checkpoint is None else checkpoint
        if step is None or step not in checkpoints.steps():
            raise CheckpointError(f"run {str(run.path)!r} has no checkpoint {step if step is not None else ''}".strip())
        if not 0 <= seed < config.train.num_seeds:
            raise ValueError(f"seed {seed} is not in this run (train.num_seeds = {config.train.num_seeds})")
        meta = checkpoints.meta(step)
        _check_same_config(checkpoints, step, meta, config)
        if config.agent.algorithm == "ppo":
            from atsd3_jax import ppo

            return ppo.load_policy(config, checkpoints, step)
        if config.agent.algorithm == "cmaes":
            from atsd3_jax import es

            return es.load_policy(config, checkpoints, step)
        return _load_off_policy(config, checkpoints, step, seed)
    finally:
        checkpoints.close()


def _load_off_policy(config: Config, checkpoints: Checkpoints, step: int, seed: int) -> Policy:
    from atsd3_jax.train import Trainer

    trainer = Trainer(config)
    targets = _abstract_items(trainer, with_buffer=False)
    if config.agent.attention:
        abstract_buffer = trainer.abstract_state().buffer
        pool = jax.eval_shape(lambda b: _policy_pool(trainer, b), abstract_buffer)
        rep = sharding.replicated(trainer.mesh)
        targets["policy_pool"] = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=rep), pool)
    restored = checkpoints.restore(step, targets)
    learner_state = jax.tree.map(lambda x: np.asarray(x)[seed], restored["state"].learner)
    learner = trainer.learner
    pool, sampler = None, None
    if config.agent.attention:
        pool = jax.tree.map(lambda x: np.asarray(x)[seed], restored["policy_pool"])
        sampler = jax.jit(learner.representation.sample_pairs, static_argnums=2)
    return Policy(config, learner_state, jax.jit(learner.policy), pool, sampler)

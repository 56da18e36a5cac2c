"""Training runs on disk: the run directory, checkpoints and resume, signals, and ``load_policy``.

A run directory holds ``config.yaml`` and ``config.json`` (the resolved config), ``metrics.jsonl``
(one JSON object per chunk), ``console.log`` (everything printed), ``checkpoints/`` (orbax, see
``atsd3_jax.training.checkpoint``) and, with ``train.tensorboard``, ``tensorboard/``.

``start_run(config, run_dir)`` trains a new run, ``resume_run(run_dir, overrides)`` continues the
last checkpoint with the saved config (only ``config.RESUME_KEYS`` may change), and
``load_policy(run_dir)`` gives the trained deterministic policy (a shipped record's
``policy.msgpack.gz`` where it has no checkpoints: ``atsd3_jax.agents.sd3.checkpoint``). The
algorithm's package (``atsd3_jax.agents.AGENTS``) trains the run and loads its policies. SIGINT and
SIGTERM finish the chunk in flight, save a checkpoint and end the run (a second SIGINT aborts at
once).

With ``train.keep_best`` an off-policy run also keeps ``best/``: one checkpoint (without the
replay buffer) holding, per seed, the state at the in-training evaluation with the highest return
so far; ``load_policy(run_dir, checkpoint="best")`` loads it. Its meta gives each seed's return and
chunk. After a resume the best may come from a stretch of training that was redone.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from atsd3_jax import agents
from atsd3_jax.agents.controller import whole_controller
from atsd3_jax.agents.policy import Policy
from atsd3_jax.agents.sd3.best import BEST
from atsd3_jax.config import Config
from atsd3_jax.training.checkpoint import CheckpointError, Checkpoints
from atsd3_jax.training.run_dir import (
    RunDir,
    RunError,
    StopRequest,
    check_same_config,
    resume_config,
)

__all__ = [
    "Policy",
    "RunDir",
    "RunError",
    "load_policy",
    "resume_config",
    "resume_run",
    "start_run",
]


def _execute(config: Config, run: RunDir, resume_step: int | None):
    stop = StopRequest(run.log)
    run.log(f"run directory: {run.path}")
    with stop.installed():
        result = agents.trainer_of(config.agent.algorithm).train_run(config, run, resume_step, stop)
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
    run.unpack()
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
    repeat folded in (``atsd3_jax.agents.controller``; a stateful policy for a residual run); False: the
    learned policy alone, acting in the env it trained in (``atsd3_jax.agents.residual.policy_env``).
    Either acts without the env's training wheels (:func:`without_training_wheels`)."""
    policy = _load_learned(run_dir, seed, checkpoint)
    policy = dataclasses.replace(policy, config=without_training_wheels(policy.config))
    return whole_controller(policy) if whole else policy


def without_training_wheels(config: Config) -> Config:
    """``config`` with the env's training wheels off (``env.assist_stiffness`` / ``assist_damping``):
    a run's policy is judged, evaluated and deployed without them."""
    if not getattr(config.env, "assisted", False):
        return config
    env = config.env.replace(assist_stiffness=(), assist_damping=())
    return dataclasses.replace(config, env=env, train=dataclasses.replace(config.train, assist_anneal_transitions=0))


def _load_learned(run_dir: str | Path, seed: int, checkpoint: int | str | None) -> Policy:
    run = RunDir.open(run_dir)
    config = run.read_config()
    if not 0 <= seed < config.train.num_seeds:
        raise ValueError(f"seed {seed} is not in this run (train.num_seeds = {config.train.num_seeds})")
    agent = agents.checkpoints_of(config.agent.algorithm)
    shipped = run.path / getattr(agent, "POLICY_FILE", "")
    if checkpoint is None and shipped.is_file() and not run.checkpoint_dir.is_dir():  # a shipped record
        return agent.load_shipped(config, shipped, seed)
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
        check_same_config(checkpoints, step, checkpoints.meta(step), config)
        return agent.load_policy(config, checkpoints, step, seed)
    finally:
        checkpoints.close()

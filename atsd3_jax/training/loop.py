"""The run loop every algorithm shares: the position between chunks, the watchdog, progress and
ETA, the time budget, the checkpoint schedule and its meta, the stop signals and resume.

An algorithm gives ``run_chunks`` one function that advances its state by one chunk (an SD3
chunk of env steps and updates, one CMA-ES generation) and gets back a ``TrainResult``; brax's PPO,
whose loop is brax's own, uses the same ``Position``, ``CheckpointSchedule`` and
``resume_position`` from its progress callback.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from atsd3_jax import config as config_lib
from atsd3_jax.config import Config
from atsd3_jax.training.checkpoint import Checkpoints
from atsd3_jax.training.run_dir import CHECKPOINT_FORMAT, StopRequest, check_same_config
from atsd3_jax.training.watchdog import Watchdog


@dataclass
class Position:
    """Where a run stands between chunks (what a checkpoint stores besides the state)."""

    chunk: int = 0
    env_steps: int = 0  # transitions per seed so far
    episodes_total: float = 0.0  # finished episodes, mean over seeds
    updates_from: int = 0  # no updates before this many transitions (a resume without the buffer refills it)
    wall_s: float = 0.0  # training wall time before this process (resumed runs)


@dataclass
class TrainResult:
    state: Any
    history: list[dict[str, Any]] = field(default_factory=list)
    trainer: Any = None  # the SD3 family's Trainer (None for CMA-ES and PPO)
    position: Position = field(default_factory=Position)
    stopped: bool = False  # ended early by ``after_chunk`` (a signal)
    budget_reached: bool = False  # ended early by ``train.time_budget_s``


@dataclass
class Chunk:
    """What one chunk of an algorithm returns to ``run_chunks``."""

    state: Any
    record: dict[str, Any]  # the chunk's metrics (``run_chunks`` adds position, timing and ETA)
    env_steps: int  # transitions per seed it took
    episodes: float  # episodes it finished (mean over seeds)
    transitions: int  # transitions over all seeds (for steps/s)
    compile_s: float = 0.0  # the compile time of its program (the first chunk of a process)
    compile_wait_s: float | None = None  # of its wall time, waiting for that compile (None: compile_s)


def checkpoint_meta(config: Config, position: Position, wall_s: float, **extra) -> dict[str, Any]:
    """The meta every checkpoint carries: format, algorithm, position and the resolved config."""
    return {
        "format": CHECKPOINT_FORMAT,
        "algorithm": config.agent.algorithm,
        "position": {**dataclasses.asdict(position), "wall_s": wall_s},
        "config": config_lib.to_dict(config),
        **extra,
    }


def resume_position(checkpoints: Checkpoints, step: int, config: Config) -> tuple[dict[str, Any], Position]:
    """A checkpoint's meta (checked against ``config``) and the position it saved."""
    meta = checkpoints.meta(step)
    check_same_config(checkpoints, step, meta, config)
    return meta, Position(**meta["position"])


class CheckpointSchedule:
    """``train.checkpoint_every_chunks`` and the saves it calls for: every that many chunks, at
    the last chunk and when a signal asks the run to stop."""

    def __init__(self, config: Config, checkpoints: Checkpoints, stop: StopRequest, log: Callable[[str], None]):
        self.config, self.checkpoints, self.stop, self.log = config, checkpoints, stop, log
        self.every = config.train.checkpoint_every_chunks

    def due(self, chunk: int, last: bool) -> bool:
        return last or self.stop.signal_name is not None or bool(self.every and chunk % self.every == 0)

    def save(self, position: Position, items: dict[str, Any], wall_s: float, **extra) -> Path:
        t0 = time.perf_counter()
        path = self.checkpoints.save(position.chunk, items, checkpoint_meta(self.config, position, wall_s, **extra))
        self.log(f"checkpoint {path.name} saved in {time.perf_counter() - t0:.1f} s")
        return path


def eta_seconds(timed: list[tuple[float, float]], remaining_work: list[float]) -> tuple[float, bool]:
    """The time left: ``timed`` holds (work, seconds) of the chunks run so far, ``remaining_work``
    each chunk still to run's work (its learner updates). A chunk is taken to cost a + b x work:
    a is the mean time of the work-free chunks timed (0 if none), b the mean of (seconds - a) / work
    over those with work. Returns (seconds, lower_bound): with work ahead and none timed yet, the
    estimate counts the work-free part alone and is a lower bound."""
    if not timed:
        return 0.0, bool(remaining_work)
    free = [s for w, s in timed if w <= 0]
    a = sum(free) / len(free) if free else 0.0
    worked = [(w, s) for w, s in timed if w > 0]
    if not worked:
        return a * len(remaining_work), any(w > 0 for w in remaining_work)
    b = sum(max(s - a, 0.0) / w for w, s in worked) / len(worked)
    return sum(a + b * w for w in remaining_work), False


def run_chunks(
    config: Config,
    state: Any,
    position: Position,
    total: int,
    chunk: Callable[[Any, Position], Chunk],
    *,
    unit: str = "chunk",
    length_key: str = "train.total_env_steps",
    compiling: str = "",
    log: Callable[[str], None] | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
    evaluate: Callable[[Any, int, bool], dict[str, Any] | None] | None = None,
    after_chunk: Callable[[Any, dict[str, Any], Position, bool], bool] | None = None,
    revise: Callable[[Any, dict[str, Any]], Any] | None = None,
    result: TrainResult | None = None,
    chunk_work: Callable[[int], float] | None = None,
) -> TrainResult:
    """Advance ``state`` from ``position`` to ``total`` chunks with ``chunk(state, position)``.

    Each chunk's record gets its position (``chunk``, ``env_steps``, ``episodes_total``),
    ``<unit>_s``, steps/s, the run's wall time and ETA; then ``evaluate(state, chunk, last)`` may add
    an evaluation, ``progress(record)`` reports it, and ``after_chunk(state, record, position,
    last)`` (files, checkpoints) returns True to stop there; ``revise(state, record)``, between the
    evaluation and the rest, may return a changed state to go on from (``train.rollback_drop``).
    ``train.time_budget_s`` and ``train.watchdog_s`` apply; ``length_key`` is the config key that
    sets ``total``; ``compiling`` names the program the first chunk builds. ``chunk_work(i)``: chunk
    i's work in learner updates (0-based), for an ETA that counts the update phase before it starts
    (``eta_seconds``; the record's ``eta_lower_bound`` says when no update has been timed yet);
    without it, the ETA is the chunks left x the last one's time."""
    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    t = config.train
    result = result or TrainResult(state, [], None, position)
    result.position = position
    if position.chunk >= total:
        log(
            f"the run is complete at {unit} {position.chunk} ({position.env_steps:,} env steps); "
            f"raise {length_key} to continue"
        )
        result.state = state
        return result
    start_time, wall_before = time.perf_counter(), position.wall_s
    watchdog = Watchdog(t.watchdog_s).start()
    try:
        first = position.chunk
        timed: list[tuple[float, float]] = []  # (work, seconds) of the chunks this process ran
        for i in range(first, total):
            watchdog.beat(f"{unit} {i + 1}/{total}" + (" (compiling)" if i == first else ""))
            if i == first and compiling:
                log(f"compiling the {compiling} ...")
            t0 = time.perf_counter()
            out = chunk(state, position)
            state = out.state
            if i == first and compiling:
                log(f"compiled in {out.compile_s:.1f} s")
            chunk_s = time.perf_counter() - t0 - (out.compile_s if out.compile_wait_s is None else out.compile_wait_s)
            position.chunk, position.env_steps = i + 1, position.env_steps + out.env_steps
            position.episodes_total += out.episodes
            record = {"chunk": i + 1, "env_steps": position.env_steps, **out.record,
                      "episodes_total": position.episodes_total, f"{unit}_s": chunk_s,
                      "sps": out.transitions / max(chunk_s, 1e-9)}  # fmt: skip
            elapsed = wall_before + time.perf_counter() - start_time
            over_budget = t.time_budget_s > 0 and elapsed >= t.time_budget_s
            last = i + 1 == total or over_budget
            if evaluate is not None:
                watchdog.beat(f"evaluating after {unit} {i + 1}")
                record.update(evaluate(state, i + 1, last) or {})
            if revise is not None:
                state = revise(state, record)
            record["wall_s"] = wall_before + time.perf_counter() - start_time
            if chunk_work is None:
                record["eta_s"] = (total - i - 1) * chunk_s
            else:
                timed.append((chunk_work(i), chunk_s))
                record["eta_s"], record["eta_lower_bound"] = eta_seconds(
                    timed, [chunk_work(j) for j in range(i + 1, total)]
                )
            result.history.append(record)
            (progress or (lambda r: None))(record)
            if after_chunk is not None:
                watchdog.beat(f"saving after {unit} {i + 1}")
                if after_chunk(state, record, position, last):
                    result.stopped = True
                    break
            if over_budget:
                log(
                    f"time budget of {t.time_budget_s:,.0f} s reached after {position.env_steps:,} env steps; "
                    "raise train.time_budget_s on --resume to continue"
                )
                result.budget_reached = True
                break
        result.state = state
    finally:
        watchdog.stop()
    return result

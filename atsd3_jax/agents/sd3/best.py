"""``train.keep_best``: an SD3-family run's best policies so far, in ``<run>/best``."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import numpy as np

from atsd3_jax.agents.sd3.checkpoint import restore_policy_items, state_items
from atsd3_jax.config import Config
from atsd3_jax.training.checkpoint import Checkpoints
from atsd3_jax.training.loop import checkpoint_meta
from atsd3_jax.training.run_dir import RunDir, check_same_config

BEST = "best"  # load_policy's checkpoint name, and the run's directory, of the best policies (train.keep_best)


def _inf_for_none(values) -> np.ndarray:
    """Per-seed cycle RMSEs as logged (None: no complete gait cycle) -> floats, inf for None."""
    return np.array([np.inf if x is None else x for x in values], np.float64)


def rollback_seeds(returns, best_returns, drop: float) -> np.ndarray:
    """The seeds whose evaluation return fell below their best so far by more than ``drop`` x its
    size (``train.rollback_drop``; none without a best yet, or with ``drop`` 0)."""
    returns, best = np.asarray(returns, np.float64), np.asarray(best_returns, np.float64)
    if drop <= 0:
        return np.zeros(returns.shape, bool)
    return np.isfinite(best) & (returns < best - drop * np.abs(best))


def merge_seeds(take: np.ndarray, source, target):
    """``target`` (device arrays, leading axis the seed) with the seeds where ``take`` holds replaced
    by ``source``'s (host arrays of the same structure), each leaf placed as ``target``'s."""

    def merge(new, old):
        mask = take.reshape((-1,) + (1,) * (np.ndim(new) - 1))
        return jax.device_put(np.where(mask, np.asarray(new), np.asarray(old)), old.sharding)

    return jax.tree.map(merge, source, target)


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
        items = jax.device_get({k: v for k, v in state_items(trainer, state, False).items() if v is not None})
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
        meta = checkpoint_meta(self.config, position, record["wall_s"], **best, best_chunk_per_seed=self.chunks)
        self.checkpoints.save(position.chunk, items, meta)
        self.held = items
        if self.config.train.best_by == "return":
            seeds = ", ".join(f"{s} ({returns[s]:.2f})" for s in np.flatnonzero(improved))
            log(f"best evaluation return so far at chunk {position.chunk} for seed(s) {seeds}: saved to {BEST}/")
        else:
            seeds = ", ".join(f"{s} (walked {self.walked[s]:.2f}, gait RMSE {self.gait_rmse[s]:.3f} SD)"
                              for s in np.flatnonzero(improved))  # fmt: skip
            log(f"best evaluation gait so far at chunk {position.chunk} for seed(s) {seeds}: saved to {BEST}/")

    def rollback(self, trainer, state, record: dict[str, Any], log: Callable[[str], None]):
        """``train.rollback_drop``: the state with the learner of every seed whose evaluation in
        ``record`` fell below its best so far restored to that best's (``record`` gets
        ``rollback_seeds``, their count); before ``update`` sees the record."""
        if "eval/episode_return_per_seed" not in record or self.config.train.rollback_drop == 0:
            return state
        returns = record["eval/episode_return_per_seed"]
        seeds = rollback_seeds(returns, self.returns, self.config.train.rollback_drop)
        record["rollback_seeds"] = int(seeds.sum())
        if not seeds.any():
            return state
        held = self.held
        if held is None:  # resumed: the best is on disk
            held = jax.device_get(restore_policy_items(self.config, self.checkpoints, self.checkpoints.latest(),
                                                       trainer))  # fmt: skip
        listed = ", ".join(f"{s} ({returns[s]:.2f} against {self.returns[s]:.2f})" for s in np.flatnonzero(seeds))
        factor = self.config.train.rollback_step_factor
        log(f"evaluation return dropped for seed(s) {listed}: learner restored to the best's (chunk "
            f"{', '.join(str(self.chunks[s]) for s in np.flatnonzero(seeds))})"
            + (f", its steps x {factor:g}" if factor < 1 else ""))  # fmt: skip
        learner = merge_seeds(seeds, held["state"].learner, state.learner)
        if factor < 1:  # from the seed's step factor before the rollback, not the best's
            lowered = np.asarray(state.learner.step_log_scale) + np.where(seeds, np.log(factor), 0.0)
            learner = learner.replace(step_log_scale=jax.device_put(
                lowered.astype(np.float32), state.learner.step_log_scale.sharding))  # fmt: skip
        return state.replace(learner=learner)

    def close(self) -> None:
        self.checkpoints.close()

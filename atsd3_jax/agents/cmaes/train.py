"""A CMA-ES run: one generation per chunk of the shared run loop (``atsd3_jax.training.loop``).

``metrics.jsonl`` has one line per generation (best, mean and best-so-far fitness, survival,
distance, speed, sigma, timings), orbax checkpoints hold the whole ES state (exact resume), and
``params_best.txt`` / ``params_mean.txt`` are written in osim-rl's format with every checkpoint.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import jax

from atsd3_jax.agents import reflex
from atsd3_jax.agents.cmaes.es import ESState, ReflexES, next_assist_scale
from atsd3_jax.config import Config
from atsd3_jax.training.checkpoint import Checkpoints
from atsd3_jax.training.loop import CheckpointSchedule, Chunk, Position, TrainResult, resume_position, run_chunks
from atsd3_jax.training.run_dir import RunDir, StopRequest


def _save(run: RunDir, schedule: CheckpointSchedule, es: ReflexES, state: ESState, position: Position,
          wall_s: float, assist_scale: float) -> Path:  # fmt: skip
    path = schedule.save(position, {"es_state": state}, wall_s, best_params=es.best_params(state).tolist(),
                         assist_scale=assist_scale)  # fmt: skip
    for name, values in (("params_best.txt", es.best_params(state)), ("params_mean.txt", es.mean_params(state))):
        tmp = run.path / (name + ".tmp")
        reflex.save_params(tmp, values)
        tmp.replace(run.path / name)
    return path


def train_run(config: Config, run: RunDir, resume_step: int | None, stop: StopRequest) -> TrainResult:
    """CMA-ES for ``config`` in run directory ``run`` (``atsd3_jax.training.run``); returns a
    ``TrainResult`` whose ``state`` is the final ``ESState``."""
    es_cfg, t = config.es, config.train
    es = ReflexES(config)
    checkpoints = Checkpoints(run.checkpoint_dir, t.keep_checkpoints)
    schedule = CheckpointSchedule(config, checkpoints, stop, run.log)
    position = Position()
    assist = {"scale": 1.0}  # the training wheels' scale (es.assist_decay), kept in each checkpoint's meta
    if resume_step is None:
        state = es.init(t.seed)
    else:
        meta, position = resume_position(checkpoints, resume_step, config)
        state = checkpoints.restore(resume_step, {"es_state": es.abstract_state()})["es_state"]
        assist["scale"] = float(meta.get("assist_scale", 1.0))
        run.log(f"resumed CMA-ES from checkpoint {resume_step} (generation {position.chunk})")
    run.log(
        f"CMA-ES over the {es_cfg.controller} reflex controller ({len(es.indices)} of {len(es.start)} parameters, "
        f"population {es_cfg.population}, sigma {es_cfg.sigma}) on {config.env_name}"
        f"{' (' + config.env.model + ' model)' if hasattr(config.env, 'model') else ''}: "
        f"{es_cfg.generations} generations of {es_cfg.population} x {es_cfg.episodes} episodes x {es.steps} steps "
        f"({es.env_steps_per_generation:,} env steps each) on {es.mesh.size} device(s)"
    )
    if resume_step is None and es_cfg.generations == 0:  # record the start parameters as the run's policy
        _save(run, schedule, es, state, position, 0.0, assist["scale"])
    first = position.chunk

    def generation(state: ESState, position: Position) -> Chunk:
        state, metrics = es.generation(state, assist["scale"])
        metrics = {k: float(v) for k, v in jax.device_get(metrics).items()}
        scale = next_assist_scale(assist["scale"], metrics["walked_full"], config)
        if scale != assist["scale"]:  # the wheels come down: the best so far was found with more of them
            state = es.restart_best(state)
            run.log(f"training wheels x {scale:g} from generation {position.chunk + 2}")
            assist["scale"] = scale
        record = {"generation": position.chunk + 1, "episode_return_mean": metrics["fitness_mean"], **metrics}
        return Chunk(state, record, es.env_steps_per_generation, es.batch_size, es.env_steps_per_generation,
                     es.compile_s if position.chunk == first else 0.0)  # fmt: skip

    def after_generation(state: ESState, record: dict[str, Any], position: Position, last: bool) -> bool:
        run.append_metrics(record, t.tensorboard)
        if schedule.due(position.chunk, last):
            _save(run, schedule, es, state, position, record["wall_s"], assist["scale"])
        return stop.signal_name is not None

    try:
        return run_chunks(
            config, state, position, es_cfg.generations, generation, unit="generation", length_key="es.generations",
            compiling=f"generation ({es.batch_size} envs x {es.steps} steps)", log=run.log,
            progress=lambda r: run.log(format_progress(r)), after_chunk=after_generation,
        )  # fmt: skip
    finally:
        checkpoints.close()


WHEELS = "assist_scale"


def format_progress(record: dict[str, Any]) -> str:
    return (
        f"gen {record['generation']:>4} | fitness best {record['fitness_best']:8.2f} mean {record['fitness_mean']:8.2f}"
        f" (so far {record['fitness_best_so_far']:8.2f}) | survival {record['survival']:.2f}"
        f" | full {record['walked_full']:.2f} | dist best {record['distance_best']:6.2f} m"
        f" | metabolic best {record['metabolic_best']:.4f} | gait RMSE best {record['gait_rmse_sd_best']:.2f} SD"
        f" | sigma {record['sigma']:.4f}{f' | wheels x {record[WHEELS]:g}' if WHEELS in record else ''}"
        f" | {record['generation_s']:.1f} s/gen"
    )

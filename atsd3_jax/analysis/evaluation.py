"""Evaluate a trained run: a deterministic batched rollout, recorded, then gait analysis.

``record_rollout`` steps ``episodes`` envs for ``seconds`` in one jitted ``lax.scan`` with the
run's deterministic policy and records what ``L2M2019Env.gait_record`` gives after every step,
plus ``alive`` (False from the step a pelvis falls below the termination height on, or the
integration explodes: ``envs.wrappers.is_stable``). Truncation
at the env's step limit is ignored, so a rollout may be longer than a training episode.
``evaluate_run`` writes ``<run>/eval/gait_metrics.json`` and ``eval/rollout.npz`` (seed k > 0 of a
multi-seed run: ``eval/seed<k>/``).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

import envs
from atsd3_jax.agents.controller import acting_env
from atsd3_jax.agents.policy import Policy
from atsd3_jax.analysis import gait
from atsd3_jax.errors import EvaluationError
from atsd3_jax.training import program_cache, runtime
from atsd3_jax.training.program_cache import ProgramCache
from atsd3_jax.training.run import load_policy
from atsd3_jax.training.run_dir import RunDir
from envs.gait_reward import load_normative
from envs.wrappers import VmapWrapper, is_stable

EVAL_DIR = "eval"
ROLLOUT_STARTS = "rolling out"  # what ``evaluate_run`` logs once its rollout program is ready


def gait_env(policy: Policy):
    """The env ``policy`` acts in, which must record gait (``l2m2019``): the bare env for a whole
    controller (``load_policy``'s default), else the run's policy env; built once per env config."""
    if not hasattr(envs.get_default_config(policy.config.env_name), "gait_speed"):
        raise EvaluationError(f"gait evaluation needs the l2m2019 env; this run trained on {policy.config.env_name!r}")
    return acting_env(policy)


def episode_returns(record: dict[str, np.ndarray]) -> list[float]:
    """Each episode's return over its alive steps of a ``record_rollout`` recording (the rollout
    goes on after a fall, where a body on the ground may leave the numbers finite or not)."""
    return [float(x) for x in np.where(record["alive"], record["reward"], 0.0).sum(axis=0)]


def record_rollout(
    policy: Policy, episodes: int = 8, seconds: float = 10.0, seed: int = 0, on_start: Callable[[], None] | None = None
) -> dict[str, np.ndarray]:
    """Roll out ``policy`` deterministically in ``episodes`` envs for ``seconds``: [T, B, ...] arrays.
    ``on_start()`` runs once the rollout program is compiled, just before it runs."""
    if episodes < 1 or seconds <= 0:
        raise EvaluationError(f"need episodes >= 1 and seconds > 0, got {episodes} and {seconds}")
    env = gait_env(policy)
    steps = max(1, math.ceil(seconds / env.dt - 1e-9))
    run = _rollout_program(policy.config, episodes, steps, policy).compiled()
    if on_start is not None:
        on_start()
    out = jax.device_get(run(policy.params, policy.pool, jax.random.PRNGKey(seed)))
    return {k: np.asarray(v) for k, v in out.items()}


_PROGRAMS: dict[tuple, Any] = {}


def _rollout_program(config, episodes: int, steps: int, policy: Policy):
    """The jitted rollout of one config, size and parameter structure, built once per process
    (policies of the same config compute the same function; their parameters are arguments)."""
    key = (config, episodes, steps, policy.bare_env, jax.tree.structure((policy.params, policy.pool)))
    if key not in _PROGRAMS:
        env = gait_env(policy)
        batched = VmapWrapper(env)
        apply, sampler, init_carry, step_fn = policy.apply, policy.sampler, policy.init_carry, policy.step_fn

        def act(params, pool, key, t, carry, obs):
            if step_fn is not None:  # a stateful policy (the reflex controller)
                return step_fn(params, carry, obs)
            pairs = None if sampler is None else sampler(pool, jax.random.fold_in(key, t), episodes)
            return carry, apply(params, obs, pairs)

        def run(params, pool, key):
            state = batched.reset(jax.random.split(key, episodes))
            policy_carry = None if init_carry is None else init_carry(params, episodes)

            def step(carry, t):
                state, policy_carry, alive = carry
                policy_carry, action = act(params, pool, key, t, policy_carry, state.obs)
                state = batched.step(state, action)
                record = jax.vmap(env.gait_record)(state)
                alive = alive & ~record["fallen"] & is_stable(state)
                return (state, policy_carry, alive), {**record, "alive": alive, "reward": state.reward}

            init = (state, policy_carry, jnp.ones(episodes, bool))
            _, records = jax.lax.scan(step, init, jnp.arange(steps))
            return records

        # exported once per config and size, and reused by later processes (atsd3_jax.training.program_cache)
        programs = ProgramCache(runtime.program_cache_dir())
        example = (policy.params, policy.pool, jax.random.PRNGKey(0))
        key_parts = {**program_cache.config_key(config), "episodes": episodes, "steps": steps,
                     "bare_env": policy.bare_env}  # fmt: skip
        _PROGRAMS[key] = programs.jit("rollout", run, example, key_parts)
    return _PROGRAMS[key]


def analyse_record(record: dict[str, np.ndarray], dt: float, speed_group: str,
                   cfg: gait.SegmentationConfig | None = None) -> gait.GaitAnalysis:  # fmt: skip
    """``gait.analyse`` against the Schwartz 2008 curves of ``speed_group``."""
    return gait.analyse(record, dt, load_normative(speed_group), speed_group, cfg)


def evaluate_run(run_dir: str | Path, episodes: int = 8, seconds: float = 10.0, seed: int = 0,
                 checkpoint: int | str | None = None, speed_group: str | None = None,
                 log=print) -> dict[str, Any]:  # fmt: skip
    """Evaluate a run's policy; writes ``eval/gait_metrics.json`` and ``eval/rollout.npz``; returns the JSON."""
    run = RunDir.open(run_dir)
    policy = load_policy(run.path, seed=seed, checkpoint=checkpoint)
    env = gait_env(policy)
    speed_group = speed_group or policy.config.env.gait_speed
    start = time.perf_counter()
    announce = f"{ROLLOUT_STARTS} {episodes} episode(s) x {seconds:g} s of {policy.config.agent.variant} ..."
    record = record_rollout(policy, episodes, seconds, on_start=lambda: log(announce))
    rollout_s = time.perf_counter() - start
    analysis = analyse_record(record, env.dt, speed_group)
    result = analysis.to_json()
    result["run"] = {"run_dir": str(run.path), "variant": policy.config.agent.variant, "seed": seed,
                     "checkpoint": checkpoint, "episodes": episodes, "seconds": seconds,
                     "rollout_s": rollout_s}  # fmt: skip
    result["episode_return"] = episode_returns(record)
    out = eval_dir(run.path, seed)
    out.mkdir(parents=True, exist_ok=True)
    _write_json(out / "gait_metrics.json", result)
    np.savez_compressed(out / "rollout.npz", dt=env.dt, **record)
    log(gait.format_table(result))
    log(f"wrote {out / 'gait_metrics.json'} and rollout.npz ({rollout_s:.1f} s of rollout incl. compile)")
    return result


def eval_dir(run_dir: str | Path, seed: int = 0) -> Path:
    """Where ``evaluate_run`` writes: ``<run>/eval`` for seed 0, ``<run>/eval/seed<k>`` for the others."""
    return Path(run_dir) / EVAL_DIR / (f"seed{seed}" if seed else "")


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1) + "\n")
    tmp.replace(path)


def load_rollout(run_dir: str | Path, seed: int = 0) -> tuple[dict[str, np.ndarray], float]:
    """The rollout ``evaluate_run`` saved, and its control step."""
    path = eval_dir(run_dir, seed) / "rollout.npz"
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: run `atsd3 evaluate {run_dir}` first")
    with np.load(path) as f:
        data = {k: f[k] for k in f.files}
    return data, float(data.pop("dt"))

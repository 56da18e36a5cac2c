"""The PPO baseline: brax's ``brax.training.agents.ppo`` on the project's envs, through the same
run directory, metrics, checkpoints and ``load_policy`` as the SD3 family.

brax's PPO acts in [-1, 1] (tanh-squashed Gaussian); ``BraxTrainingEnv`` maps that onto the env's
action bounds and gives brax's training loop the state it expects (``pipeline_state``; ``info``
keys ``truncation``, ``episode_done``, ``episode_metrics``, ``steps``) over the project's own
batched auto-reset wrapper, so every episode starts from a fresh reset computed in its step (new
target field), rather than from brax's cached first state. (The SD3 trainer draws its restart
states before each chunk instead: brax's loop here has no place between its programs for that.)

One metrics line and one checkpoint per brax evaluation (``ppo.num_evals`` over the run). A
record's ``episode_return_mean`` is the deterministic evaluation's return (brax reports training
episodes only through debug callbacks). Resume restores the normaliser, policy and value
parameters of the last checkpoint and trains the remaining steps; brax re-initialises its Adam
state, env states and PRNG, so a resumed PPO run continues, but is not the same trajectory.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
from brax.envs.base import State as BraxState
from brax.training.agents.ppo import train as brax_ppo

from atsd3_jax.agents.ppo.networks import abstract_params, network_factory, to_env_action
from atsd3_jax.agents.residual import policy_env
from atsd3_jax.config import Config
from atsd3_jax.training.checkpoint import Checkpoints
from atsd3_jax.training.loop import Position, TrainResult, checkpoint_meta, resume_position
from atsd3_jax.training.run_dir import RunDir, StopRequest
from atsd3_jax.training.watchdog import Watchdog
from envs.mjx_env import MjxEnv, State
from envs.wrappers import wrap_for_training

_BRAX_INFO = ("steps", "episode_metrics", "eval_metrics")
# the ppo.* keys that brax's ppo.train takes as they are
BRAX_PPO_KEYS = (
    "learning_rate",
    "entropy_cost",
    "discounting",
    "gae_lambda",
    "clipping_epsilon",
    "unroll_length",
    "batch_size",
    "num_minibatches",
    "num_updates_per_batch",
    "normalize_observations",
    "reward_scaling",
)


def _jax_compat() -> None:
    """brax 0.14.2 (the newest) calls ``jax.device_put_replicated``, which jax 0.10 removed from its
    public API (the implementation is still in ``jax._src.api``); put it back for brax."""
    if "device_put_replicated" not in vars(jax):
        from jax._src import api

        jax.device_put_replicated = api.device_put_replicated


class StopTraining(Exception):
    """Raised from brax's progress callback to end a run after its checkpoint (a signal)."""


class BraxTrainingEnv:
    """A batched env in brax's training shape over the project's auto-reset wrapper."""

    def __init__(self, env: MjxEnv):
        self.env = wrap_for_training(env)
        self.low, self.high = float(env.action_low), float(env.action_high)
        self.observation_size, self.action_size = env.observation_size, env.action_size

    def reset(self, rng: jax.Array) -> BraxState:
        return self._to_brax(self.env.reset(rng))

    def step(self, state: BraxState, action: jax.Array) -> BraxState:
        info = {k: v for k, v in state.info.items() if k not in _BRAX_INFO}
        metrics = {k: v for k, v in state.metrics.items() if k != "reward"}
        ours = State(state.pipeline_state, state.obs, state.reward, state.done, metrics, info)
        return self._to_brax(self.env.step(ours, to_env_action(action, self.low, self.high)))

    @staticmethod
    def _to_brax(state: State) -> BraxState:
        info = dict(state.info)
        ended = info["episode_done"] > 0
        info["steps"] = jnp.where(ended, info["finished_length"], info["episode_length"].astype(jnp.float32))
        info["episode_metrics"] = {"sum_reward": info["finished_return"], "length": info["finished_length"]}
        return BraxState(state.data, state.obs, state.reward, state.done, dict(state.metrics), info)


def train_run(config: Config, run: RunDir, resume_step: int | None, stop: StopRequest) -> TrainResult:
    """brax PPO for ``config`` in run directory ``run`` (see ``atsd3_jax.training.run``). Returns a
    ``TrainResult`` whose ``state`` is the final (normaliser, policy, value) parameters."""
    t, p = config.train, config.ppo
    base_env = policy_env(config)
    obs_size, action_size = base_env.observation_size, base_env.action_size
    checkpoints = Checkpoints(run.checkpoint_dir, t.keep_checkpoints)
    offset, evals_done, restore_params, wall_before = 0, 0, None, 0.0
    if resume_step is not None:
        meta, _ = resume_position(checkpoints, resume_step, config)
        target = {"ppo_params": abstract_params(config, obs_size, action_size)}
        restore_params = checkpoints.restore(resume_step, target)["ppo_params"]
        offset, evals_done = meta["position"]["env_steps"], meta["position"]["chunk"]
        wall_before = meta["position"]["wall_s"]
        run.log(f"resumed PPO from checkpoint {resume_step} ({offset:,} env steps; Adam state and env states restart)")
    remaining = t.total_env_steps - offset
    position = Position(evals_done, offset, 0.0, wall_before)
    result = TrainResult(restore_params, [], None, position)
    if remaining <= 0:
        run.log(f"the run is complete at {offset:,} env steps; raise train.total_env_steps to train further")
        checkpoints.close()
        return result

    start = time.perf_counter()
    watchdog = Watchdog(t.watchdog_s).start()
    latest: dict = {}
    state = {"evals": evals_done}

    def policy_params_fn(current_step, make_policy, params):
        latest["params"] = params

    def progress_fn(current_step, metrics):
        if current_step == 0 and resume_step is not None:
            return  # brax's initial evaluation of the restored parameters
        now = time.perf_counter()
        state["evals"] += 1
        env_steps = offset + int(current_step)
        length = float(metrics.get("eval/avg_episode_length", 0.0))
        record = {
            "chunk": state["evals"],
            "env_steps": env_steps,
            "episode_return_mean": float(metrics.get("eval/episode_reward", float("nan"))),
            "eval/episode_return": float(metrics.get("eval/episode_reward", float("nan"))),
            "eval/episode_length": length,
            "sps": float(metrics.get("training/sps", 0.0)),
            "wall_s": wall_before + now - start,
            "eta_s": max(t.total_env_steps - env_steps, 0) / max(float(metrics.get("training/sps", 0.0)), 1e-9)
            if "training/sps" in metrics
            else None,
        }
        for key, value in metrics.items():
            name = key.removeprefix("eval/episode_")
            if key.startswith("eval/episode_reward/") and not key.endswith("_std") and length > 0:
                record[name] = float(value) / length  # per-step mean of each reward term
            elif key.startswith("training/") and key not in ("training/sps", "training/walltime"):
                record["learner/" + key.removeprefix("training/")] = float(value)
        result.history.append(record)
        position.chunk, position.env_steps, position.wall_s = state["evals"], env_steps, record["wall_s"]
        run.append_metrics(record, t.tensorboard)
        run.log(
            f"steps {env_steps:>9,} | eval return {record['eval/episode_return']:9.2f} | {record['sps']:,.0f} steps/s"
        )
        meta = checkpoint_meta(config, Position(state["evals"], env_steps), record["wall_s"])
        if "params" in latest:  # brax's first evaluation (step 0) comes before any parameters are handed out
            checkpoints.save(state["evals"], {"ppo_params": latest["params"]}, meta)
            run.log(f"checkpoint {state['evals']} saved")
        watchdog.beat(f"PPO evaluation {state['evals']}")
        if stop.signal_name is not None:
            raise StopTraining

    _jax_compat()
    run.log(f"ppo on {config.env_name}: {remaining:,} env steps, {p.num_evals} evaluations (compiling ...)")
    watchdog.beat("compiling and running brax PPO")
    try:
        _, params, _ = brax_ppo.train(
            environment=BraxTrainingEnv(base_env),
            num_timesteps=remaining,
            wrap_env_fn=lambda env, **_: env,
            episode_length=t.eval_max_steps or base_env.episode_steps,  # brax's evaluator only
            num_envs=t.num_envs,
            **{key: getattr(p, key) for key in BRAX_PPO_KEYS},
            max_grad_norm=p.max_grad_norm or None,
            network_factory=network_factory(config),
            seed=t.seed + evals_done,
            num_evals=max(p.num_evals, 2),
            num_eval_envs=max(t.eval_envs, 1),
            deterministic_eval=True,
            max_devices_per_host=t.num_devices or None,
            use_pmap_on_reset=False,
            restore_params=restore_params,
            progress_fn=progress_fn,
            policy_params_fn=policy_params_fn,
        )
        result.state = params
    except StopTraining:
        result.state, result.stopped = latest.get("params"), True
    finally:
        watchdog.stop()
        checkpoints.close()
    return result

"""A shipped SD3-family policy: its parameters and its config, nothing to train on.

``save_policy(run_dir, learner_state, pool)`` writes ``<run>/policy.msgpack.gz`` (gzip'd msgpack): per seed,
what acting needs (the actors, the critics that pick SD3's actor and score AT_SD3's attention
pairs, the autoencoder, the observation statistics, and with attention the pairs' pool of 1,024
transitions, its states in float16 where that is exact), without the optimiser states, the target
networks or the replay buffer.
``load_policy(config, path, seed)`` rebuilds the networks from the config alone (no trainer, no
env program) and gives the same ``Policy`` that the run's checkpoint gives (tested).
"""

from __future__ import annotations

import gzip
from pathlib import Path
from typing import Any

import jax
import numpy as np
from flax import serialization

from atsd3_jax import replay_buffer as rb
from atsd3_jax.config import Config
from atsd3_jax.learner import LearnerState, make_learner
from atsd3_jax.policy import Policy
from atsd3_jax.residual import policy_env

POLICY_FILE = "policy.msgpack.gz"
ACTING_FIELDS = ("actor_params", "critic_params", "ae_params", "obs_stats")  # what LearnerState acting reads
FORMAT = 1


def save_policy(run_dir: str | Path, learner_state: LearnerState, pool: rb.ReplayBufferState | None) -> Path:
    """Write ``policy.msgpack.gz`` into ``run_dir``: the acting fields of ``learner_state`` (all seeds,
    leading axis [num_seeds]) and, with attention, the pool's observations, actions and sizes."""
    tree: dict[str, Any] = {"format": FORMAT}
    tree["learner"] = {f: serialization.to_state_dict(getattr(learner_state, f)) for f in ACTING_FIELDS
                       if getattr(learner_state, f) is not None}  # fmt: skip
    if pool is not None:
        tree["pool"] = {"obs": _half_if_exact(pool.data.obs), "action": pool.data.action, "size": pool.size}
    path = Path(run_dir) / POLICY_FILE
    tmp = path.with_suffix(".tmp")
    data = serialization.msgpack_serialize(jax.tree.map(np.asarray, jax.device_get(tree)))
    tmp.write_bytes(gzip.compress(data, compresslevel=9, mtime=0))  # mtime 0: the same bytes for the same policy
    tmp.replace(path)
    return path


def _half_if_exact(x) -> np.ndarray:
    """float16 where that loses nothing (the pool's states come from a float16 replay buffer)."""
    x = np.asarray(jax.device_get(x))
    half = x.astype(np.float16)
    return half if np.array_equal(half.astype(x.dtype), x) else x


def load_policy(config: Config, path: str | Path, seed: int = 0) -> Policy:
    """The deterministic policy of seed ``seed`` in a ``policy.msgpack.gz`` (acting in the run's env)."""
    tree = serialization.msgpack_restore(gzip.decompress(Path(path).read_bytes()))
    if tree.get("format") != FORMAT:
        raise ValueError(f"{path}: not a policy file of format {FORMAT} (format {tree.get('format')!r})")
    one = jax.tree.map(lambda x: np.asarray(x)[seed], {k: v for k, v in tree.items() if k != "format"})
    env = policy_env(config)
    learner = make_learner(env.observation_size, env.action_size, config.agent, float(env.action_low),
                           float(env.action_high))  # fmt: skip
    template = jax.eval_shape(learner.init, jax.random.PRNGKey(0))
    acting = {f: serialization.from_state_dict(getattr(template, f), one["learner"].get(f, {}))
              if getattr(template, f) is not None else None for f in ACTING_FIELDS}  # fmt: skip
    state = LearnerState(target_actor_params=None, target_critic_params=None, actor_opt_state=None,
                         critic_opt_state=None, num_updates=None, ae_opt_state=None, **acting)  # fmt: skip
    pool = None
    if config.agent.attention:
        p = one["pool"]
        pool = rb.ReplayBufferState(rb.Transition(p["obs"], p["action"], None, None, None), np.int32(0), p["size"])
    return acting_policy(config, learner, state, pool)


def acting_policy(config: Config, learner, learner_state: LearnerState, pool) -> Policy:
    """The deterministic ``Policy`` of one seed's learner state (and, with attention, its pool)."""
    sampler = jax.jit(learner.representation.sample_pairs, static_argnums=2) if config.agent.attention else None
    return Policy(config, learner_state, jax.jit(learner.policy), pool if config.agent.attention else None, sampler)

"""SD3-family checkpoints and policies: what a checkpoint holds, and the policy it gives.

A run's checkpoint holds the training state (learner, env states, PRNG, parameter noise), with
``train.checkpoint_buffer`` the replay buffer, and with attention the policy pool (``POLICY_POOL``
transitions per seed drawn from the buffer: what acting samples its pairs from).
``load_policy(config, checkpoints, step, seed)`` reads from a checkpoint only the leaves acting
needs (orbax's partial restore) and rebuilds the networks from the config: no trainer, no env
program.

A shipped policy: ``save_policy(run_dir, learner_state, pool)`` writes ``<run>/policy.msgpack.gz``
(gzip'd msgpack): per seed, what acting needs (the actors, the critics that pick SD3's actor and
score AT_SD3's attention pairs, the autoencoder's encoder (its decoder too where the paper code's
features are its output), the observation statistics, and with attention the pairs' pool of 1,024
transitions, its states in float16 where that is exact), without the optimiser states, the target
networks or the replay buffer. ``repack_policy`` drops what acting does not read from an older file.
``load_shipped(config, path, seed)`` rebuilds the networks from the config alone and gives the
same ``Policy`` that the run's checkpoint gives (tested).
"""

from __future__ import annotations

import functools
import gzip
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import serialization

from atsd3_jax.agents.policy import Policy
from atsd3_jax.agents.residual import policy_env
from atsd3_jax.agents.sd3 import replay_buffer as rb
from atsd3_jax.agents.sd3.learner import LearnerState, make_learner
from atsd3_jax.config import Config
from atsd3_jax.errors import CheckpointError
from atsd3_jax.training import sharding
from atsd3_jax.training.checkpoint import Checkpoints, abstract_like, leaf_paths

POLICY_POOL = 1024  # transitions per seed kept with each checkpoint for acting with attention
POLICY_FILE = "policy.msgpack.gz"
ACTING_FIELDS = ("actor_params", "critic_params", "ae_params", "obs_stats")  # what LearnerState acting reads
FORMAT = 1


# ----- a run's checkpoints ----------------------------------------------------------------------
def state_items(trainer, state, save_buffer: bool) -> dict[str, Any]:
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


def zero_fillable(path: str) -> bool:
    """Whether a training state's leaf may be missing from an older checkpoint and restore as zero:
    one of the env's per-step metrics, which every step overwrites, or the learner's step factor
    (its log; 0: the steps as configured)."""
    return ".env_state.metrics[" in path or path.endswith(".learner.step_log_scale")


def abstract_items(trainer, with_buffer: bool) -> dict[str, Any]:
    full = trainer.abstract_state()
    shardings = trainer.state_shardings()
    targets = {"state": abstract_like(full.replace(buffer=None), shardings.replace(buffer=None))}
    if with_buffer:
        targets["buffer"] = abstract_like(full.buffer, shardings.buffer)
    return targets


def restore_policy_items(config: Config, checkpoints: Checkpoints, step: int, trainer) -> dict[str, Any]:
    """An off-policy checkpoint's items less the replay buffer, placed as ``trainer`` places them:
    the training state and, with attention, the policy pool (what ``train.keep_best`` merges)."""
    targets = abstract_items(trainer, with_buffer=False)
    if config.agent.attention:
        abstract_buffer = trainer.abstract_state().buffer
        pool = jax.eval_shape(lambda b: _policy_pool(trainer, b), abstract_buffer)
        rep = sharding.replicated(trainer.mesh)
        targets["policy_pool"] = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=rep), pool)
    return checkpoints.restore(step, targets, fillable=zero_fillable)


# ----- shipped policies -------------------------------------------------------------------------
def save_policy(
    run_dir: str | Path, config: Config, learner_state: LearnerState, pool: rb.ReplayBufferState | None
) -> Path:
    """Write ``policy.msgpack.gz`` into ``run_dir``: the acting fields of ``learner_state`` (all seeds,
    leading axis [num_seeds]) as ``config``'s acting reads them and, with attention, the pool's
    observations, actions and sizes."""
    tree: dict[str, Any] = {"format": FORMAT}
    tree["learner"] = {f: serialization.to_state_dict(getattr(learner_state, f)) for f in ACTING_FIELDS
                       if getattr(learner_state, f) is not None}  # fmt: skip
    if pool is not None:
        tree["pool"] = {"obs": _half_if_exact(pool.data.obs), "action": pool.data.action, "size": pool.size}
    return _write_policy_tree(Path(run_dir) / POLICY_FILE, _acting_only(config, tree))


def repack_policy(path: str | Path, config: Config) -> bool:
    """Rewrite a ``policy.msgpack.gz`` without what ``config``'s acting never reads (an older file's
    decoder); False where there was nothing to drop. The policy acts the same (tested)."""
    path = Path(path)
    tree = _read_policy_tree(path)
    slim = _acting_only(config, tree)
    if slim == tree:
        return False
    _write_policy_tree(path, slim)
    return True


def _acting_only(config: Config, tree: dict[str, Any]) -> dict[str, Any]:
    """``tree`` (a policy file's) less the autoencoder's decoder where acting uses the encoder alone
    (``agent.ae_paper_features`` false: the features are the latent)."""
    ae = tree.get("learner", {}).get("ae_params")
    if config.agent.ae_paper_features or not ae or "decoder" not in ae.get("params", {}):
        return tree
    params = {k: v for k, v in ae["params"].items() if k != "decoder"}
    return {**tree, "learner": {**tree["learner"], "ae_params": {**ae, "params": params}}}


def _write_policy_tree(path: Path, tree: dict[str, Any]) -> Path:
    tmp = path.with_suffix(".tmp")
    data = serialization.msgpack_serialize(jax.tree.map(np.asarray, jax.device_get(tree)))
    tmp.write_bytes(gzip.compress(data, compresslevel=9, mtime=0))  # mtime 0: the same bytes for the same policy
    tmp.replace(path)
    return path


def _read_policy_tree(path: Path) -> dict[str, Any]:
    tree = serialization.msgpack_restore(gzip.decompress(path.read_bytes()))
    if tree.get("format") != FORMAT:
        raise ValueError(f"{path}: not a policy file of format {FORMAT} (format {tree.get('format')!r})")
    return tree


def _half_if_exact(x) -> np.ndarray:
    """float16 where that loses nothing (the pool's states come from a float16 replay buffer)."""
    x = np.asarray(jax.device_get(x))
    half = x.astype(np.float16)
    return half if np.array_equal(half.astype(x.dtype), x) else x


def load_shipped(config: Config, path: str | Path, seed: int = 0) -> Policy:
    """The deterministic policy of seed ``seed`` in a ``policy.msgpack.gz`` (acting in the run's env)."""
    tree = _acting_only(config, _read_policy_tree(Path(path)))
    one = jax.tree.map(lambda x: np.asarray(x)[seed], {k: v for k, v in tree.items() if k != "format"})
    learner = acting_learner(config)
    template = jax.eval_shape(learner.init, jax.random.PRNGKey(0))
    template = _acting_only(config, {"learner": {f: getattr(template, f) for f in ACTING_FIELDS}})["learner"]
    acting = {f: serialization.from_state_dict(template[f], one["learner"].get(f, {}))
              if template[f] is not None else None for f in ACTING_FIELDS}  # fmt: skip
    pool = None
    if config.agent.attention:
        p = one["pool"]
        pool = _pool(p["obs"], p["action"], p["size"])
    return acting_policy(config, learner, _acting_state(acting), pool)


def load_policy(config: Config, checkpoints: Checkpoints, step: int, seed: int = 0) -> Policy:
    """The deterministic policy of seed ``seed`` at checkpoint ``step`` of an SD3-family run."""
    learner, acting, pool = read_acting(config, checkpoints, step)
    if not 0 <= seed < config.train.num_seeds:
        raise ValueError(f"seed {seed} is not in this run (train.num_seeds = {config.train.num_seeds})")
    one = jax.tree.map(lambda x: x[seed], (acting, pool))
    return acting_policy(config, learner, *one)


def read_acting(config: Config, checkpoints: Checkpoints, step: int):
    """(the learner, the acting fields of every seed's learner state, the policy pool or None) of
    checkpoint ``step``: only those leaves are read (orbax's partial restore), nothing to train on."""
    learner = acting_learner(config)
    template = jax.eval_shape(learner.init, jax.random.PRNGKey(0))
    abstract = _acting_state({f: getattr(template, f) for f in ACTING_FIELDS})
    paths = [".learner" + p for p in leaf_paths(abstract)]
    leaves, treedef = jax.tree.flatten(abstract)
    seeds = config.train.num_seeds
    values = []
    for path, want, got in zip(paths, leaves, checkpoints.read_leaves(step, "state", paths), strict=True):
        got = np.zeros((seeds, *want.shape), want.dtype) if got is None else got
        if got.shape != (seeds, *want.shape):
            raise CheckpointError(
                f"checkpoint {step}: {path} has shape {got.shape}, this config's is {(seeds, *want.shape)}"
            )
        values.append(got)
    pool = None
    if config.agent.attention:
        pool = _pool(*checkpoints.read_leaves(step, "policy_pool", [".data.obs", ".data.action", ".size"]))
    return learner, jax.tree.unflatten(treedef, values), pool


def acting_learner(config: Config):
    """The run's learner (networks and acting functions) for its env's sizes, built from the config."""
    env = policy_env(config)
    return make_learner(env.observation_size, env.action_size, config.agent, float(env.action_low),
                        float(env.action_high))  # fmt: skip


def _acting_state(acting: dict[str, Any]) -> LearnerState:
    """A learner state holding the acting fields and nothing else."""
    return LearnerState(target_actor_params=None, target_critic_params=None, actor_opt_state=None,
                        critic_opt_state=None, num_updates=None, ae_opt_state=None, target_ae_params=None,
                        **acting)  # fmt: skip


def _pool(obs, action, size) -> rb.ReplayBufferState:
    return rb.ReplayBufferState(rb.Transition(obs, action, None, None, None), np.zeros_like(size, np.int32), size)


def acting_policy(config: Config, learner, learner_state: LearnerState, pool) -> Policy:
    """The deterministic ``Policy`` of one seed's learner state (and, with attention, its pool)."""
    sampler = jax.jit(learner.representation.sample_pairs, static_argnums=2) if config.agent.attention else None
    return Policy(config, learner_state, jax.jit(learner.policy), pool if config.agent.attention else None, sampler)

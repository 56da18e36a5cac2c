"""Exported programs kept across processes (``atsd3_jax.training.program_cache``): a later cache hit computes
what the traced program computes, and no stale, foreign or damaged entry is ever run."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import struct

from atsd3_jax.config import make_config
from atsd3_jax.training import program_cache
from atsd3_jax.training.program_cache import ProgramCache


@struct.dataclass
class Pair:
    a: jax.Array
    b: dict


def step(pair: Pair, scale):
    return Pair(pair.a * scale + 1.0, {"c": jnp.sin(pair.b["c"]) * scale}), jnp.sum(pair.a)


EXAMPLE = (Pair(jnp.arange(3.0), {"c": jnp.ones((2, 2))}), jnp.float32(2.0))


def _fresh():
    return Pair(jnp.arange(3.0), {"c": jnp.ones((2, 2))}), jnp.float32(2.0)


def _same(a, b):
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_a_stored_program_is_loaded_and_computes_what_jit_computes(tmp_path):
    first = ProgramCache(tmp_path).jit("step", step, EXAMPLE, {"config": 1})
    assert first.source == "traced" and len(list(tmp_path.glob("step-*.jaxprog"))) == 1
    again = ProgramCache(tmp_path).jit("step", step, EXAMPLE, {"config": 1})
    assert again.source == "cache"
    assert jax.tree.structure(again.out_spec) == jax.tree.structure(jax.eval_shape(step, *EXAMPLE))
    expected = jax.jit(step)(*_fresh())
    _same(first(*_fresh()), expected)
    _same(again(*_fresh()), expected)
    with pytest.raises(TypeError, match="another structure"):
        again(jnp.arange(3.0), jnp.float32(2.0))


def test_donated_arguments_are_consumed(tmp_path):
    program = ProgramCache(tmp_path).jit("step", step, EXAMPLE, {"config": 1}, donate_argnums=(0,))
    pair, scale = _fresh()
    out, _ = program(pair, scale)
    assert pair.a.is_deleted() and not scale.is_deleted()
    np.testing.assert_array_equal(np.asarray(out.a), [1.0, 3.0, 5.0])


@pytest.mark.parametrize("change", ["key_parts", "code", "platform", "shapes"])
def test_anything_that_changes_the_program_misses_the_cache(tmp_path, monkeypatch, change):
    ProgramCache(tmp_path).jit("step", step, EXAMPLE, {"config": 1})
    parts, example = {"config": 1}, EXAMPLE
    if change == "key_parts":
        parts = {"config": 2}
    elif change == "code":
        monkeypatch.setattr(program_cache, "code_version", lambda: "another version of the code")
    elif change == "platform":
        monkeypatch.setattr(program_cache, "_platform_key", lambda: {"jax": "0.0.1"})
    else:
        example = (Pair(jnp.arange(4.0), {"c": jnp.ones((2, 2))}), jnp.float32(2.0))
    assert ProgramCache(tmp_path).jit("step", step, example, parts).source == "traced"
    assert len(list(tmp_path.glob("step-*.jaxprog"))) == 2


def test_damaged_and_foreign_entries_are_never_run(tmp_path):
    cache = ProgramCache(tmp_path)
    cache.jit("step", step, EXAMPLE, {"config": 1})
    (path,) = tmp_path.glob("step-*.jaxprog")
    blob = bytearray(path.read_bytes())
    blob[-10] ^= 0xFF  # a flipped byte in the body
    path.write_bytes(bytes(blob))
    program = cache.jit("step", step, EXAMPLE, {"config": 1})
    assert program.source == "traced"  # discarded, traced again and stored
    _same(program(*_fresh()), jax.jit(step)(*_fresh()))
    assert cache.jit("step", step, EXAMPLE, {"config": 1}).source == "cache"

    def other(pair, scale):  # another program under this program's file name: refused by its key
        return Pair(pair.a - scale, pair.b), jnp.max(pair.a)

    cache.jit("other", other, EXAMPLE, {"config": 1})
    (foreign,) = tmp_path.glob("other-*.jaxprog")
    path.write_bytes(foreign.read_bytes())
    program = cache.jit("step", step, EXAMPLE, {"config": 1})
    assert program.source == "traced"
    _same(program(*_fresh()), jax.jit(step)(*_fresh()))


def test_no_directory_traces_every_time():
    assert ProgramCache(None).jit("step", step, EXAMPLE, {"config": 1}).source == "traced"


def test_config_key_covers_the_config_and_the_parameter_files_it_names(tmp_path):
    base = {"agent.base_controller": "reflex", "agent.algorithm": "td3"}
    assert program_cache.config_key(make_config(base)) != program_cache.config_key(
        make_config({**base, "agent.batch_size": 64})
    )
    params = tmp_path / "params.txt"
    params.write_text("\n".join(["1.0"] * 37))
    config = make_config({**base, "agent.base_params": str(params)})
    before = program_cache.config_key(config)
    params.write_text("\n".join(["1.0"] * 36 + ["0.5"]))  # same path, other values
    assert program_cache.config_key(config) != before
    # how long the host loop runs is not in the programs: a run extended on --resume reuses them
    longer = make_config({**base, "train.total_env_steps": 10**7, "train.time_budget_s": 60})
    assert program_cache.config_key(longer) == program_cache.config_key(make_config(base))


def test_a_trainer_from_the_cache_runs_the_same_chunk(tmp_path, monkeypatch):
    """Two trainers of one config, the second with a longer run: it loads starts, init, chunk and evaluation
    from the cache and gives bit-identical results."""
    from atsd3_jax.agents.sd3.train import Trainer
    from atsd3_jax.training import runtime

    monkeypatch.setattr(runtime, "program_cache_dir", lambda: tmp_path)
    config = make_config({"env_name": "pendulum", "agent.algorithm": "td3", "agent.actor_hidden": [16, 16],
                          "agent.critic_hidden": [16, 16], "agent.batch_size": 16, "train.num_envs": 4,
                          "train.steps_per_chunk": 10, "train.warmup_transitions": 20, "train.replay_ratio": 0.25,
                          "train.buffer_capacity": 200, "train.eval_envs": 2, "train.eval_max_steps": 20})  # fmt: skip
    results, sources = [], []
    for total in (500, 5000):  # the second run longer (as after --resume RUN train.total_env_steps=...)
        trainer = Trainer(dataclasses.replace(config, train=dataclasses.replace(config.train, total_env_steps=total)))
        state = trainer.init()
        for i in range(3):
            state, metrics = trainer.chunk(state, i * 40)
        results.append((state, metrics, trainer.evaluate(state)))
        sources.append({name: p.source for name, p in trainer._cached.items()})
    names = ("train_starts", "train_init", "train_chunk", "train_evaluate")
    assert sources == [dict.fromkeys(names, "traced"), dict.fromkeys(names, "cache")]
    _same(results[0], results[1])


def test_the_chunk_program_builds_while_the_initial_state_does(tmp_path, monkeypatch):
    """``prepare_chunk`` builds the chunk in the background; a ``chunk`` call after the build has
    finished waits for nothing, so the train loop subtracts that wait (``compile_wait_s``), not the
    build's own time (``compile_s``), from the first chunk's time."""
    from atsd3_jax.agents.sd3.train import Trainer
    from atsd3_jax.training import runtime

    monkeypatch.setattr(runtime, "program_cache_dir", lambda: tmp_path)
    config = make_config({"env_name": "pendulum", "agent.algorithm": "ddpg", "agent.actor_hidden": [8],
                          "agent.critic_hidden": [8], "agent.batch_size": 8, "train.num_envs": 2,
                          "train.steps_per_chunk": 5, "train.warmup_transitions": 10, "train.buffer_capacity": 100,
                          "train.eval_envs": 0})  # fmt: skip
    trainer = Trainer(config)
    trainer.prepare_chunk()
    state = trainer.init()
    trainer._chunk_build.result()  # as if building the initial state had taken longer than the program
    state, metrics = trainer.chunk(state, 0)
    assert trainer.compile_s > 0.5 and trainer.compile_wait_s < 0.1 * trainer.compile_s
    assert int(metrics["buffer_size"][0]) == 10

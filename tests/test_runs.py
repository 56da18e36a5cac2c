"""Runs on disk: run directory, exact resume, kill and resume, signals, bad input, load_policy, the CLI."""

import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax
import numpy as np
import pytest
import yaml

from atsd3_jax import cli
from atsd3_jax.agents.sd3.best import BestPolicies, rollback_seeds
from atsd3_jax.agents.sd3.checkpoint import ACTING_FIELDS, zero_fillable
from atsd3_jax.config import make_config
from atsd3_jax.training import run as runs
from atsd3_jax.training.checkpoint import CheckpointError, Checkpoints, leaf_paths

ROOT = Path(__file__).resolve().parents[1]

# AT_SD3 on the pendulum, small: every part of the state (AE, attention, param noise) is checkpointed.
RUN = {
    "env_name": "pendulum", "agent.attention": True, "agent.autoencoder": True, "agent.param_noise": True,
    "agent.actor_layer_norm": True, "agent.param_noise_interval": 10, "agent.actor_hidden": [32, 32],
    "agent.critic_hidden": [32, 32], "agent.batch_size": 32, "agent.num_noise_samples": 8,
    "train.num_envs": 4, "train.steps_per_chunk": 25, "train.replay_ratio": 0.25, "train.warmup_transitions": 200,
    "train.buffer_capacity": 2000, "train.total_env_steps": 800, "train.eval_envs": 2,
    "train.eval_every_chunks": 0, "train.checkpoint_every_chunks": 2, "train.keep_checkpoints": 3,
}  # fmt: skip
ARGS = [f"{k}={json.dumps(v)}" for k, v in RUN.items()]


def _params(state):
    return jax.tree.leaves(jax.device_get(state.learner))


def _assert_same(a, b):
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    """8 chunks in one go: the reference trajectory."""
    path = tmp_path_factory.mktemp("full") / "run"
    result, code = runs.start_run(make_config(RUN), path)
    assert code == 0
    return path, result


def test_run_directory_holds_config_metrics_log_and_checkpoints(full_run):
    path, _ = full_run
    saved = yaml.safe_load((path / "config.yaml").read_text())
    assert saved["env_name"] == "pendulum" and saved["agent"]["batch_size"] == 32
    assert json.loads((path / "config.json").read_text()) == saved
    records = [json.loads(line) for line in (path / "metrics.jsonl").read_text().splitlines()]
    assert [r["chunk"] for r in records] == list(range(1, 9))
    for key in ("env_steps", "wall_s", "episode_return_mean", "reward/cost", "learner/critic_loss", "sps"):
        assert key in records[-1], key
    assert records[-1]["env_steps"] == 800 and "eval/episode_return" in records[-1]
    assert Checkpoints(path / "checkpoints").steps() == [4, 6, 8]  # every 2 chunks, the last 3 kept
    log = (path / "console.log").read_text()
    assert "compiled in" in log and "checkpoint 8 saved" in log


def test_resume_continues_the_same_trajectory(full_run, tmp_path):
    """4 chunks, then --resume to 8 chunks: the same parameters as 8 chunks in one go."""
    _, full = full_run
    path = tmp_path / "run"
    _, code = runs.start_run(make_config({**RUN, "train.total_env_steps": 400}), path)
    assert code == 0
    resumed, code = runs.resume_run(path, {"train.total_env_steps": 800})
    assert code == 0 and resumed.position.env_steps == 800
    _assert_same(_params(full.state), _params(resumed.state))
    noise = [jax.tree.leaves(jax.device_get(r.state.noise)) for r in (full, resumed)]
    _assert_same(*noise)
    records = [json.loads(line) for line in (path / "metrics.jsonl").read_text().splitlines()]
    assert [r["chunk"] for r in records] == list(range(1, 9))  # appended
    assert yaml.safe_load((path / "config.yaml").read_text())["train"]["total_env_steps"] == 800


def test_resume_without_the_buffer_refills_it_first(tmp_path):
    path = tmp_path / "run"
    runs.start_run(make_config({**RUN, "train.total_env_steps": 400, "train.checkpoint_buffer": False}), path)
    resumed, _ = runs.resume_run(path, {"train.total_env_steps": 800})
    updates = [r["updates"] for r in resumed.history]
    # 200 transitions to refill (the warm-up) = 2 chunks of 4 envs x 25 steps: updates resume at the
    # last step of the second chunk, as in the original warm-up
    assert updates[:3] == [0.0, 1.0, 25.0], updates
    assert np.all(np.isfinite(np.concatenate([np.ravel(x) for x in _params(resumed.state)])))


def test_finished_run_resumed_without_extension_does_nothing(full_run, tmp_path):
    path = tmp_path / "run"
    shutil.copytree(full_run[0], path)
    result, code = runs.resume_run(path)
    assert code == 0 and result.history == [] and "the run is complete" in (path / "console.log").read_text()


def test_load_policy_acts_as_the_training_time_policy(full_run):
    path, result = full_run
    policy = runs.load_policy(path)
    learner = result.trainer.learner
    seed0 = jax.tree.map(lambda x: np.asarray(x)[0], jax.device_get(result.state.learner))
    obs = np.random.default_rng(0).normal(size=(5, 3)).astype(np.float32)
    pairs = policy.sample_pairs(jax.random.PRNGKey(7), 5)
    np.testing.assert_array_equal(policy(obs, pairs), jax.jit(learner.policy)(seed0, obs, pairs))
    np.testing.assert_allclose(policy(obs, pairs), learner.policy(seed0, obs, pairs), rtol=1e-6)  # op by op
    other = policy.sample_pairs(jax.random.PRNGKey(8), 5)
    assert not np.array_equal(policy(obs, other), policy(obs, pairs))  # the pairs matter (attention)
    assert policy(obs[0]).shape == (1,)
    with pytest.raises(ValueError, match="seed 3"):
        runs.load_policy(path, seed=3)


def _policy_params(path, seed, checkpoint):
    return jax.tree.leaves(runs.load_policy(path, seed=seed, checkpoint=checkpoint).params)


def test_keep_best_keeps_each_seeds_best_evaluation_across_a_resume(full_run, tmp_path, capsys):
    """train.keep_best: best/ holds, per seed, the state of its highest in-training evaluation
    return (the same parameters as that chunk's checkpoint); a resume continues from it, and a seed
    that does not improve keeps its earlier best."""
    from atsd3_jax.agents.sd3.train import Position

    path = tmp_path / "run"
    best_run = {**RUN, "train.num_seeds": 2, "train.keep_best": True, "train.eval_every_chunks": 1,
                "train.checkpoint_every_chunks": 1, "train.keep_checkpoints": 10}  # fmt: skip
    runs.start_run(make_config({**best_run, "train.total_env_steps": 300}), path)
    result, code = runs.resume_run(path, {"train.total_env_steps": 500})
    assert code == 0
    records = [json.loads(line) for line in (path / "metrics.jsonl").read_text().splitlines()]
    returns = np.array([r["eval/episode_return_per_seed"] for r in records])  # [chunks, seeds]
    best = Checkpoints(path / "best", create=False)
    meta = best.meta(best.latest())
    np.testing.assert_allclose(meta["best_return_per_seed"], returns.max(axis=0), rtol=1e-6)
    chunks = meta["best_chunk_per_seed"]
    assert chunks == [int(np.argmax(returns[:, s])) + 1 for s in range(2)] and best.latest() == max(chunks)
    assert best.steps() == [best.latest()]
    for seed in range(2):
        _assert_same(_policy_params(path, seed, "best"), _policy_params(path, seed, chunks[seed]))
    assert "best evaluation return so far at chunk" in (path / "console.log").read_text()

    # seed 0 improves, seed 1 does not: seed 1's best comes back from disk unchanged
    config = make_config({**best_run, "train.total_env_steps": 500})
    keeper = BestPolicies(runs.RunDir.open(path), config)
    record = {"eval/episode_return_per_seed": [np.inf, -np.inf], "wall_s": 0.0}
    keeper.update(result.trainer, result.state, record, Position(chunk=99), lambda _: None)
    keeper.close()
    assert best.latest() == 99 and best.meta(99)["best_chunk_per_seed"] == [99, chunks[1]]
    learner = result.state.learner  # what a loaded policy holds: its acting fields
    acting = learner.replace(**{f.name: None for f in dataclasses.fields(learner) if f.name not in ACTING_FIELDS})
    final = jax.tree.leaves(jax.tree.map(lambda x: np.asarray(x)[0], jax.device_get(acting)))
    _assert_same(_policy_params(path, 0, "best"), final)
    _assert_same(_policy_params(path, 1, "best"), _policy_params(path, 1, chunks[1]))
    best.close()

    # train.rollback_drop: a seed whose evaluation return falls by more than the fraction gets its
    # best's learner back (here from disk, as after a resume), placed as the live one; the other
    # seed (best return inf: nothing is below it by a fraction) keeps its own
    rollback = BestPolicies(runs.RunDir.open(path), make_config({**best_run, "train.total_env_steps": 500,
                                                                  "train.rollback_drop": 0.5}))  # fmt: skip
    best_1 = rollback.returns[1]
    record = {"eval/episode_return_per_seed": [-1e9, best_1 - 0.6 * abs(best_1) - 1e-3]}
    state = rollback.rollback(result.trainer, result.state, record, lambda _: None)
    rollback.close()
    assert record["rollback_seeds"] == 1
    rolled = jax.device_get(state.learner.replace(**{f.name: None for f in dataclasses.fields(learner)
                                                      if f.name not in ACTING_FIELDS}))  # fmt: skip
    _assert_same(jax.tree.leaves(jax.tree.map(lambda x: np.asarray(x)[1], rolled)), _policy_params(path, 1, chunks[1]))
    _assert_same(jax.tree.leaves(jax.tree.map(lambda x: np.asarray(x)[0], rolled)), final)
    live = jax.tree.leaves(result.state.learner)
    assert all(a.sharding == b.sharding for a, b in zip(jax.tree.leaves(state.learner), live, strict=True))
    np.testing.assert_array_equal(np.asarray(state.learner.step_log_scale), [0.0, 0.0])  # the factor: 1
    # a checkpoint from before the step factor restores it as log 0 (zero-filled), and only it
    learner_fillable = [p for p in leaf_paths(result.state) if zero_fillable(p) and "env_state" not in p]
    assert learner_fillable == [".learner.step_log_scale"]
    # train.rollback_step_factor: the rolled-back seed's steps shrink by the factor from its own
    # factor before the rollback (here log 0.5), not the best's; the other seed's stay
    lowering = BestPolicies(runs.RunDir.open(path), make_config({**best_run, "train.total_env_steps": 500,
                                                                  "train.rollback_drop": 0.5,
                                                                  "train.rollback_step_factor": 0.25}))  # fmt: skip
    halved = jax.device_put(np.log(np.float32([1.0, 0.5])), result.state.learner.step_log_scale.sharding)
    before = result.state.replace(learner=result.state.learner.replace(step_log_scale=halved))
    record = {"eval/episode_return_per_seed": [-1e9, best_1 - 0.6 * abs(best_1) - 1e-3]}
    lowered = lowering.rollback(result.trainer, before, record, lambda _: None)
    lowering.close()
    np.testing.assert_allclose(np.exp(np.asarray(lowered.learner.step_log_scale)), [1.0, 0.125], rtol=1e-6)
    assert lowered.learner.step_log_scale.sharding == result.state.learner.step_log_scale.sharding
    with pytest.raises(ValueError, match=r"train\.rollback_step_factor"):
        make_config({**best_run, "train.rollback_step_factor": 0.5})  # without rollback_drop
    np.testing.assert_array_equal(rollback_seeds([1.0, 4.0, 0.0], [2.0, 5.0, -np.inf], 0.25), [True, False, False])
    assert not rollback_seeds([0.0], [10.0], 0.0).any()
    with pytest.raises(ValueError, match=r"train\.rollback_drop"):
        make_config({**RUN, "train.rollback_drop": 0.5})  # without keep_best
    with pytest.raises(CheckpointError, match="kept no best policy"):
        runs.load_policy(full_run[0], checkpoint="best")
    with pytest.raises(ValueError, match="'last'"):
        runs.load_policy(full_run[0], checkpoint="last")
    with pytest.raises(SystemExit) as exited:  # argparse's own error
        cli.main(["evaluate", str(path), "--checkpoint", "latest"])
    assert exited.value.code == 2
    assert "'latest' is not a checkpoint number or 'best'" in capsys.readouterr().err


def test_best_by_gait_ranks_walking_first_then_the_gait_rmse(tmp_path):
    """train.best_by=gait: a seed improves on more evaluation episodes walking the whole
    evaluation, or as many with a lower cycle RMSE (none: no complete cycle, never lower); a
    higher return alone does not count."""
    config = make_config({**RUN, "train.num_seeds": 5, "train.keep_best": True, "train.best_by": "gait"})
    run = runs.RunDir.create(tmp_path / "run", config)
    keeper = BestPolicies(run, config)
    keeper.walked, keeper.gait_rmse = np.array([1.0, 0.5, 1.0, 1.0, 0.0]), np.array([1.5, 1.0, 1.5, 1.5, np.inf])
    record = {"eval/episode_return_per_seed": [0.0, 0.0, 0.0, 1e6, 1e6],
              "eval/walked_per_seed": [1.0, 0.75, 0.75, 1.0, 0.0],
              "eval/gait_cycle_rmse_sd_per_seed": [1.2, 3.0, 0.5, 1.5, None]}  # fmt: skip
    np.testing.assert_array_equal(keeper.improved(record), [True, True, False, False, False])
    keeper.close()
    by_return = BestPolicies(run, make_config({**RUN, "train.num_seeds": 5, "train.keep_best": True}))
    np.testing.assert_array_equal(by_return.improved(record), [True] * 5)  # from -inf
    by_return.close()
    with pytest.raises(ValueError, match=r"train\.best_by"):
        make_config({**RUN, "train.best_by": "rmse"})


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # orbax's event loop, on failure
def test_corrupt_and_mismatched_checkpoints_give_clear_errors(full_run, tmp_path):
    path = tmp_path / "run"
    shutil.copytree(full_run[0], path)
    for f in (path / "checkpoints" / "8" / "state").rglob("*"):
        if f.is_file() and f.parent.name == "d":
            f.write_bytes(b"garbage")
    with pytest.raises(CheckpointError, match=r"checkpoints/8.*could not be restored.*chunk 6"):
        runs.resume_run(path, {"train.total_env_steps": 900})
    (path / "checkpoints" / "6" / "meta" / "metadata").write_text("{not json")
    with pytest.raises(CheckpointError, match=r"checkpoints/6.*unreadable"):
        runs.load_policy(path, checkpoint=6)
    other = tmp_path / "other"
    shutil.copytree(full_run[0], other)
    config = yaml.safe_load((other / "config.yaml").read_text())
    config["agent"]["batch_size"] = 16
    (other / "config.yaml").write_text(yaml.safe_dump(config))
    with pytest.raises(CheckpointError, match=r"another config \(agent\.batch_size: 32 in the checkpoint, 16 here"):
        runs.resume_run(other, {"train.total_env_steps": 900})
    with pytest.raises(CheckpointError, match="no complete checkpoint"):
        empty = tmp_path / "empty"
        runs.RunDir.create(empty, make_config(RUN))
        runs.resume_run(empty)


def _cli(*argv, expect=0):
    code = cli.main(list(argv))
    assert code == expect
    return code


@pytest.mark.parametrize(
    "argv, words",
    [
        (["agent.batch_sise=3"], ["agent.batch_sise", "unknown config key"]),
        (["agent.batch_size=abc"], ["agent.batch_size", "int", "abc"]),
        (["agent.batch_size=-4"], ["agent.batch_size", ">= 1", "-4"]),
        (["train.buffer_capacity=100"], ["train.buffer_capacity", "agent.batch_size (256)"]),
        (["agent=ppo3"], ["agent.algorithm", "sd3, td3, ddpg, ppo"]),
        (["--config", "configs/nope.yaml"], ["configs/nope.yaml", "not found"]),
        (["batch_size"], ["key=value", "batch_size"]),
        (["ppo.batch_size=3"], ["ppo.batch_size", "multiple of train.num_envs (32)"]),
        (["agent=ppo", "train.keep_best=true"], ["train.keep_best", "sd3, td3, ddpg"]),
    ],
)
def test_bad_arguments_fail_before_anything_runs(argv, words, capsys, tmp_path):
    _cli("train", "--run-dir", str(tmp_path / "run"), *argv, expect=2)
    err = capsys.readouterr().err
    assert err.startswith("atsd3: error: ") and len(err.strip().splitlines()) == 1, err
    for word in words:
        assert word in err, (word, err)
    assert not (tmp_path / "run").exists()


def test_bad_resume_requests_are_refused_and_nothing_is_lost(full_run, tmp_path, capsys):
    path = tmp_path / "run"
    shutil.copytree(full_run[0], path)
    before = {p: p.read_bytes() for p in path.rglob("*") if p.is_file()}
    _cli("train", "--resume", str(path), "agent.batch_size=64", expect=2)
    assert "agent.batch_size cannot change" in capsys.readouterr().err
    _cli("train", "--resume", str(tmp_path / "missing"), expect=2)
    assert "not a run directory" in capsys.readouterr().err
    _cli("train", "--run-dir", str(path), *ARGS, expect=2)
    assert "already exists and is not empty" in capsys.readouterr().err
    assert before == {p: p.read_bytes() for p in path.rglob("*") if p.is_file()}


def test_show_config_and_help(capsys):
    _cli("show-config", "--config", str(ROOT / "configs" / "td3.yaml"), "agent.batch_size=64")
    shown = yaml.safe_load(capsys.readouterr().out)
    assert shown["agent"]["algorithm"] == "td3" and shown["agent"]["batch_size"] == 64
    _cli("show-config", "--json")
    default = json.loads(capsys.readouterr().out)
    assert default["agent"]["attention"] and default["agent"]["param_noise"] and default["env_name"] == "l2m2019"
    for argv in (["--help"], ["train", "--help"]):
        with pytest.raises(SystemExit):
            cli.main(argv)
        out = capsys.readouterr().out
        assert "agent.batch_size=256" in out and "minibatch per update" in out and "train.total_env_steps=" in out


# what a command that fails on its config, or prints its help, may have imported (none of JAX, MuJoCo)
_IMPORT_PROBE = """
import sys
from atsd3_jax import cli
try:
    code = cli.main(sys.argv[1:])
except SystemExit as exit_:
    code = exit_.code
heavy = sorted(m for m in ("jax", "jaxlib", "mujoco", "flax", "orbax", "brax") if m in sys.modules)
sys.stderr.write("HEAVY " + ",".join(heavy) + "\\n")
sys.exit(code)
"""


@pytest.mark.parametrize(
    ("argv", "code", "stream", "starts"),
    [
        (["--help"], 0, "stdout", "usage: atsd3"),
        (["train", "--help"], 0, "stdout", "usage: atsd3 train"),
        (["train", "agent.batch_sise=3"], 2, "stderr", "atsd3: error: unknown config key 'agent.batch_sise'"),
        (["train", "--resume", "no/such/run"], 2, "stderr", "atsd3: error: 'no/such/run' is not a run directory"),
        (["evaluate", "no/such/run"], 2, "stderr", "atsd3: error: 'no/such/run' is not a run directory"),
    ],
)
def test_help_and_config_errors_print_only_their_own_text_and_import_no_jax(argv, code, stream, starts):
    """No "Failed to import warp" lines or other stray output, and neither JAX nor MuJoCo imported."""
    out = subprocess.run([sys.executable, "-c", _IMPORT_PROBE, *argv], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == code, out
    err_lines = out.stderr.splitlines()
    assert err_lines[-1] == "HEAVY ", out.stderr  # nothing heavy was imported
    text = {"stdout": out.stdout, "stderr": "\n".join(err_lines[:-1])}
    assert text[stream].startswith(starts), text
    other = "stderr" if stream == "stdout" else "stdout"
    assert text[other] == "", text
    if stream == "stderr":
        assert len(text["stderr"].splitlines()) == 1, text


def test_importing_the_env_prints_nothing():
    """mujoco.mjx's optional Warp backend prints two lines at import without Warp: filtered."""
    probe = "import envs, envs.l2m2019; envs.load('pendulum')"
    out = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout == "" and "warp" not in out.stderr.lower(), out


def test_parse_overrides():
    got = cli.parse_overrides(["a=1e6", "b=0.5", "c=true", "d=[64, 64]", "e=sd3", "f=1e-4", "g="])
    assert got == {"a": 1_000_000, "b": 0.5, "c": True, "d": [64, 64], "e": "sd3", "f": 1e-4, "g": ""}


# ----- the real command line, in subprocesses ----------------------------------------------------
def _spawn(*argv):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(
        [sys.executable, "-m", "atsd3_jax.cli", *argv],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def _wait_for(predicate, proc, timeout=300):
    end = time.time() + timeout
    while time.time() < end:
        if predicate():
            return
        if proc.poll() is not None:
            raise AssertionError(f"exited early ({proc.returncode}):\n{proc.stdout.read()}")
        time.sleep(0.2)
    proc.kill()
    raise AssertionError("timed out")


def _records(path):
    return runs.RunDir(path).read_metrics()


def test_sigint_saves_a_checkpoint_and_resume_finishes_the_same_run(full_run, tmp_path):
    path = tmp_path / "run"
    proc = _spawn("train", "--run-dir", str(path), *ARGS, "train.checkpoint_every_chunks=1")
    _wait_for(lambda: len(_records(path)) >= 1, proc)
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=300)
    assert proc.returncode == 128 + signal.SIGINT, out
    stopped_at = Checkpoints(path / "checkpoints").latest()
    assert "SIGINT: finishing the chunk in flight" in out and f"checkpoint {stopped_at} saved" in out
    assert stopped_at == len(_records(path)) < 8
    resumed, code = runs.resume_run(path)
    assert code == 0
    _assert_same(_params(full_run[1].state), _params(resumed.state))


def test_sigkill_keeps_earlier_checkpoints_and_resume_finishes_the_same_run(full_run, tmp_path):
    path = tmp_path / "run"
    proc = _spawn("train", "--run-dir", str(path), *ARGS, "train.checkpoint_every_chunks=1")

    def saved():
        return Checkpoints(path / "checkpoints", create=False).steps() if (path / "checkpoints").is_dir() else []

    _wait_for(lambda: len(saved()) >= 2, proc)
    proc.kill()
    proc.communicate()
    steps = saved()
    assert steps and steps[-1] < 8
    for step in steps:  # every complete checkpoint is readable
        runs.load_policy(path, checkpoint=step)
    resumed, code = runs.resume_run(path)
    assert code == 0
    assert [r["chunk"] for r in _records(path)] == list(range(1, 9))
    _assert_same(_params(full_run[1].state), _params(resumed.state))


def test_cli_smoke_run_on_the_leg(smoke_leg_run):
    """configs/smoke.yaml through `atsd3 train` in a fresh process: completes, writes everything."""
    path, out = smoke_leg_run
    assert "compiling the training chunk" in out and "compiled in" in out
    records = _records(path)
    assert len(records) == 4 and records[-1]["env_steps"] == 160 and records[-1]["updates"] == 10
    for record in records:  # AT_SD3 (attention, AE, param noise) on the leg: no NaN, no unstable reset
        assert all(np.isfinite(v) for v in record.values() if isinstance(v, float)), record
        assert record["unstable_resets"] == 0
    assert Checkpoints(path / "checkpoints").latest() == 4
    policy = runs.load_policy(path)
    action = policy(np.zeros(339, np.float32))
    assert action.shape == (22,) and np.all((action >= 0) & (action <= 1))


PPO_ARGS = [
    "agent=ppo", "env_name=pendulum", "train.num_envs=8", "train.total_env_steps=20000", "train.eval_envs=4",
    "ppo.batch_size=16", "ppo.num_minibatches=4", "ppo.unroll_length=10", "ppo.num_evals=4",
    "ppo.policy_hidden=[32,32]", "ppo.value_hidden=[32,32]",
]  # fmt: skip


def test_ppo_through_the_same_cli_run_directory_and_checkpoints(tmp_path):
    path = tmp_path / "ppo"
    _cli("train", "--run-dir", str(path), *PPO_ARGS)
    records = _records(path)
    assert [r["chunk"] for r in records] == [1, 2, 3, 4] and records[0]["env_steps"] == 0
    assert records[-1]["env_steps"] >= 20000
    for key in ("episode_return_mean", "eval/episode_return", "reward/cost", "learner/policy_loss", "sps", "wall_s"):
        assert key in records[-1] and np.isfinite(records[-1][key]), key
    assert Checkpoints(path / "checkpoints").steps() == [3, 4]  # keep 2
    policy = runs.load_policy(path)
    action = policy(np.zeros((6, 3), np.float32))
    assert action.shape == (6, 1) and np.all(np.abs(action) <= 2.0)
    steps_before = records[-1]["env_steps"]
    _cli("train", "--resume", str(path), "train.total_env_steps=40000")
    records = _records(path)
    assert records[-1]["env_steps"] > steps_before and records[-1]["chunk"] > 4
    assert "resumed PPO from checkpoint 4" in (path / "console.log").read_text()


@pytest.mark.extended  # 286 s on a cold cache in CI (brax compiles 4 MJX programs): `pytest -m extended`
def test_ppo_preset_runs_on_the_leg(tmp_path):
    """configs/ppo.yaml, shortened: brax PPO on the 22-muscle leg, actions mapped onto [0, 1]."""
    path = tmp_path / "ppo_leg"
    _cli(
        "train", "--config", str(ROOT / "configs" / "ppo.yaml"), "--run-dir", str(path), "train.num_envs=8",
        "train.total_env_steps=2000", "train.eval_envs=2", "train.eval_max_steps=50", "ppo.batch_size=8",
        "ppo.num_minibatches=2", "ppo.unroll_length=10", "ppo.num_evals=2", "ppo.policy_hidden=[64,64]",
        "ppo.value_hidden=[64,64]",
    )  # fmt: skip
    records = _records(path)
    assert len(records) == 2 and all(np.isfinite(r["eval/episode_return"]) for r in records)
    action = runs.load_policy(path)(np.zeros(339, np.float32))
    assert action.shape == (22,) and np.all((action >= 0) & (action <= 1))


def test_a_checkpoint_lacking_leaves_restores_them_as_zeros_only_where_allowed(tmp_path):
    """``Checkpoints.restore(fillable=...)``: leaves the checkpoint lacks (an env metric added by a
    later version) are zeros where allowed; another missing leaf, or an extra one, is an error."""
    import jax.numpy as jnp

    def abstract(tree):
        return jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=x.sharding), tree)

    old = {"metrics": {"b": jnp.arange(3.0)}, "w": jnp.ones((2, 2)), "z": jnp.zeros((0,))}
    checkpoints = Checkpoints(tmp_path / "checkpoints")
    checkpoints.save(1, {"state": old}, {"position": {}})
    new = {"metrics": {"a": jnp.ones(4), "b": jnp.zeros(3), "c": jnp.ones(())}, "w": jnp.zeros((2, 2)),
           "z": jnp.zeros((0,))}  # fmt: skip
    with pytest.raises(CheckpointError, match="item 'state' has another structure"):
        checkpoints.restore(1, {"state": abstract(new)})
    restored = checkpoints.restore(1, {"state": abstract(new)}, fillable=lambda p: "['metrics']" in p)["state"]
    np.testing.assert_array_equal(restored["metrics"]["a"], np.zeros(4))
    np.testing.assert_array_equal(restored["metrics"]["b"], np.arange(3.0))
    assert float(restored["metrics"]["c"]) == 0.0
    np.testing.assert_array_equal(restored["w"], np.ones((2, 2)))
    assert restored["z"].shape == (0,)
    for other in ({**new, "v": jnp.ones(2)}, {"metrics": {}, "w": jnp.ones((2, 2)), "z": jnp.zeros((0,))}):
        with pytest.raises(CheckpointError, match="another structure"):
            checkpoints.restore(1, {"state": abstract(other)}, fillable=lambda p: "['metrics']" in p)
    checkpoints.close()

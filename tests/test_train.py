"""The training loop: learning on the pendulum, determinism, seeds, 2 devices, the leg env, config errors."""

import os
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

from atsd3_jax.agents.sd3.train import train
from atsd3_jax.config import make_config

ROOT = Path(__file__).resolve().parents[1]

# The pendulum learning budget: 19,200 transitions per seed (96 episodes), 9,600 updates, 2 seeds vmapped.
PENDULUM = {
    "env_name": "pendulum", "agent.actor_hidden": [64, 64], "agent.critic_hidden": [64, 64],
    "agent.batch_size": 128, "agent.actor_learning_rate": 1e-3, "agent.critic_learning_rate": 1e-3,
    "train.num_envs": 8, "train.steps_per_chunk": 200, "train.replay_ratio": 0.5,
    "train.warmup_transitions": 2000, "train.buffer_capacity": 100_000, "train.total_env_steps": 19_200,
    "train.eval_every_chunks": 1, "train.eval_envs": 16, "train.num_seeds": 2,
}  # fmt: skip
RANDOM_POLICY_RETURN = -1200.0  # about; a swing-up policy scores about -150
LEARNED_RETURN = -300.0


def _quiet(record):
    pass


@pytest.mark.parametrize("algorithm", ["sd3", "td3"])
def test_learns_the_pendulum(algorithm):
    """Both seeds' deterministic return (16 fixed episodes), averaged over the last 3 evaluations
    (one per chunk: single evaluations dip now and then while the policy still changes), after
    25,600 transitions (at 19,200, TD3's second seed was still in such a dip with and without
    observation normalisation: benchmarks/HISTORY.md section 9)."""
    # SD3 with 10 of its 50 target samples: the same operator at a fifth of its cost (SD3's update
    # was 10x TD3's here, 116 s of the suite)
    size = {"agent.num_noise_samples": 10} if algorithm == "sd3" else {}
    config = make_config({**PENDULUM, **size, "agent.algorithm": algorithm, "train.total_env_steps": 25_600})
    result = train(config, progress=_quiet)
    last = np.array([r["eval/episode_return_per_seed"] for r in result.history[-3:]])  # [3, seeds]
    first = result.history[0]["episode_return_mean"]  # warm-up episodes: uniform random actions
    assert first < -900, first
    assert np.all(last.mean(axis=0) > LEARNED_RETURN), last


@pytest.fixture(scope="module")
def short_runs():
    base = {
        **PENDULUM, "train.total_env_steps": 3200, "train.warmup_transitions": 800, "train.eval_envs": 4,
        "train.eval_every_chunks": 0, "agent.num_noise_samples": 10,  # SD3 at a fifth of its update cost
    }  # fmt: skip
    return {
        "a": train(make_config(base), progress=_quiet),
        "again": train(make_config(base), progress=_quiet),
        "seed1": train(make_config({**base, "train.seed": 1}), progress=_quiet),
        "one_seed": train(make_config({**base, "train.num_seeds": 1}), progress=_quiet),
    }


def _leaves(result):
    return jax.tree.leaves(jax.device_get(result.state.learner))


def test_same_seed_same_run(short_runs):
    for x, y in zip(_leaves(short_runs["a"]), _leaves(short_runs["again"]), strict=True):
        np.testing.assert_array_equal(x, y)
    assert short_runs["a"].history[-1]["eval/episode_return"] == short_runs["again"].history[-1]["eval/episode_return"]


def test_seeds_differ_and_vmapped_seed_equals_its_single_run(short_runs):
    a, b = short_runs["a"].history[-1], short_runs["seed1"].history[-1]
    assert a["eval/episode_return_per_seed"] != b["eval/episode_return_per_seed"]
    r0, r1 = a["eval/episode_return_per_seed"]
    assert r0 != r1  # the two vmapped seeds are different runs
    # seed 0 of the 2-seed program is the 1-seed run: same keys, so the same warm-up transitions
    # (after that, vmapped float arithmetic may round differently and chaotic training diverges)
    solo, pair = short_runs["one_seed"].state.buffer.data, short_runs["a"].state.buffer.data
    for x, y in zip(jax.tree.leaves(jax.device_get(solo)), jax.tree.leaves(jax.device_get(pair)), strict=True):
        np.testing.assert_array_equal(x[0, :800], y[0, :800])
    assert not np.array_equal(pair.obs[0, :800], pair.obs[1, :800])


def test_chunk_metrics_and_updates(short_runs):
    history = short_runs["a"].history
    assert [r["env_steps"] for r in history] == [1600, 3200]
    assert history[0]["updates"] == (200 - 100 + 1) * 4  # updates start once 800 transitions are in
    assert history[1]["updates"] == 200 * 4 and history[1]["buffer_size"] == 3200
    for r in history:
        assert r["episodes"] == 8 * 8 / 8  # 200-step episodes, 8 envs, 200 steps per chunk
        assert np.isfinite(r["learner/critic_loss"]) and np.isfinite(r["reward/cost"])
    # a chunk's own time leaves out only what the first one waited for its program (built in the
    # background while the initial state was): a traced run and a run loaded from the program cache
    for run in ("a", "again"):
        assert all(r["chunk_s"] > 0 for r in short_runs[run].history), [r["chunk_s"] for r in short_runs[run].history]
    # a multi-seed run lists the learner's diagnostics per seed too (a one-seed run has the mean alone)
    pair, solo = history[-1], short_runs["one_seed"].history[-1]
    assert len(pair["learner/q_mean_per_seed"]) == 2 and len(pair["learner/actor_step_per_seed"]) == 2
    assert np.mean(pair["learner/q_mean_per_seed"]) == pytest.approx(pair["learner/q_mean"], rel=1e-5)
    assert pair["learner/q_mean_per_seed"][0] != pair["learner/q_mean_per_seed"][1]
    assert "learner/q_mean" in solo and "learner/q_mean_per_seed" not in solo


def test_two_devices_match_one():
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, str(ROOT / "tests" / "sharding_check.py")],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    assert "P(None, 'data')" in out.stdout and "'data': 2" in out.stdout  # the buffer really is split
    diff = float(out.stdout.split("max_param_diff")[1].split()[0])
    assert diff < 1e-5, out.stdout


# The default suite trains the leg with AT_SD3 (every learner part on, the same checks) in
# tests/test_runs.py::test_cli_smoke_run_on_the_leg; plain SD3 is covered on the pendulum.
@pytest.mark.extended  # 93 s on CI's cold cache; `pytest -m extended`
def test_leg_env_trains_a_few_chunks_without_nan():
    overrides = {
        "agent.batch_size": 32, "train.num_envs": 4, "train.steps_per_chunk": 10, "train.replay_ratio": 0.25,
        "train.warmup_transitions": 40, "train.buffer_capacity": 1000, "train.total_env_steps": 160,
        "train.eval_envs": 0,
    }  # fmt: skip
    result = train(make_config(overrides), progress=_quiet)
    assert len(result.history) == 4 and result.history[-1]["updates"] == 10
    for record in result.history:
        assert all(np.isfinite(v) for v in record.values() if isinstance(v, float)), record
        assert record["unstable_resets"] == 0
    assert all(np.all(np.isfinite(x)) for x in _leaves(result))
    assert "reward/gait_F" in result.history[-1] and result.history[-1]["learner/critic_loss"] > 0


def test_the_chunk_never_copies_the_replay_buffer():
    """The buffer is read (attention pairs, minibatches) and written in place every step; an XLA
    copy of it per step (what a gather before the same step's insert caused) costs 4x on the leg."""
    config = make_config({
        "env_name": "pendulum", "agent.attention": True, "agent.autoencoder": True, "agent.param_noise": True,
        "agent.batch_size": 32, "agent.actor_hidden": [16], "agent.critic_hidden": [16],
        "agent.num_noise_samples": 4, "train.num_envs": 4, "train.steps_per_chunk": 4,
        "train.buffer_capacity": 12_344, "train.eval_envs": 0,
    })  # fmt: skip
    from atsd3_jax.agents.sd3.train import Trainer

    trainer = Trainer(config)
    hlo = trainer.chunk_hlo()  # the program the run executes (exported, from the program cache)
    obs_buffer = "[1,12344,3]"
    assert obs_buffer in hlo
    copies = [line for line in hlo.splitlines() if obs_buffer in line and " copy(" in line]
    assert copies == [], copies[:3]


@pytest.mark.parametrize(
    "overrides, error, words",
    [
        ({"agent.batchsize": 3}, KeyError, ["agent.batchsize", "batch_size"]),
        ({"agent.batch_size": "64"}, TypeError, ["agent.batch_size", "int"]),
        ({"agent.batch_size": -1}, ValueError, ["agent.batch_size", ">= 1"]),
        ({"agent.algorithm": "ppo2"}, ValueError, ["agent.algorithm", "sd3"]),
        ({"train.buffer_capacity": 100}, ValueError, ["train.buffer_capacity", "agent.batch_size"]),
        ({"env.difficulty": 7}, ValueError, ["difficulty"]),
        ({"env_name": "walker"}, ValueError, ["env_name", "l2m2019"]),
        ({"agent.critic_hidden": [256, "x"]}, TypeError, ["agent.critic_hidden"]),
        ({"train.num_devices": 64}, ValueError, ["train.num_devices", "local devices"]),
    ],
)
def test_bad_config_is_refused_with_the_key_named(overrides, error, words):
    with pytest.raises(error) as info:
        config = make_config(overrides)
        from atsd3_jax.agents.sd3.train import Trainer

        Trainer(config)
    for word in words:
        assert word in str(info.value), str(info.value)


def test_truncated_episodes_bootstrap_from_their_last_observation(short_runs):
    """Buffer row t * num_envs + e is env e's step t; pendulum episodes end by truncation every 200 steps."""
    data = jax.device_get(short_runs["a"].state.buffer.data)
    n, steps = 8, 3200 // 8
    obs = data.obs[0, : n * steps].reshape(steps, n, -1)
    next_obs = data.next_obs[0, : n * steps].reshape(steps, n, -1)
    ends = (np.arange(steps - 1) + 1) % 200 == 0  # step t ended an episode
    same = np.all(next_obs[:-1] == obs[1:], axis=-1)  # [steps - 1, n]
    assert same[~ends].all()  # inside an episode s' is the next step's s
    assert not same[ends].any()  # at a truncation s' is the episode's last obs, not the reset obs
    assert np.all(data.discount[0, : n * steps] == 1.0)  # truncation is not termination: the target bootstraps


@pytest.mark.parametrize(("replay_ratio", "updates_per_chunk"), [(2.0, 8 * 24), (0.25, 24), (0.125, 12), (0.0, 0)])
def test_the_replay_ratio_is_updates_per_transition(replay_ratio, updates_per_chunk):
    """4 envs x 24 steps per chunk: ratio 2 gives 8 updates a step; 1/8, one every 2nd step."""
    config = make_config({
        "env_name": "pendulum", "agent.algorithm": "td3", "agent.batch_size": 16, "agent.actor_hidden": [8],
        "agent.critic_hidden": [8], "train.num_envs": 4, "train.steps_per_chunk": 24,
        "train.replay_ratio": replay_ratio, "train.warmup_transitions": 0, "train.buffer_capacity": 1000,
        "train.total_env_steps": 200, "train.eval_envs": 0,
    })  # fmt: skip
    lines = []
    result = train(config, progress=_quiet, log=lines.append)
    assert [r["updates"] for r in result.history[1:]] == [updates_per_chunk] * 2
    assert any(line.startswith(f"replay ratio: {replay_ratio:g} updates per transition") for line in lines), lines


def test_replay_ratios_that_do_not_fit_the_env_batch_are_refused():
    with pytest.raises(ValueError, match=r"train\.replay_ratio"):
        make_config({"train.num_envs": 32, "train.replay_ratio": 0.05})  # 1.6 updates per batched step
    with pytest.raises(ValueError, match=r"train\.replay_ratio"):
        make_config({"train.replay_ratio": -1.0})
    assert make_config({"train.num_envs": 32, "train.replay_ratio": 1 / 32}).train.update_schedule == (1, 1)
    assert make_config({"train.num_envs": 32, "train.replay_ratio": 1 / 64}).train.update_schedule == (1, 2)


def test_a_time_budget_ends_the_run_with_a_checkpoint_and_resume_continues(tmp_path):
    from atsd3_jax.training.run import resume_run, start_run

    config = make_config({
        "env_name": "pendulum", "agent.algorithm": "td3", "agent.batch_size": 16, "agent.actor_hidden": [8],
        "agent.critic_hidden": [8], "train.num_envs": 4, "train.steps_per_chunk": 25, "train.replay_ratio": 0.25,
        "train.warmup_transitions": 0, "train.buffer_capacity": 1000, "train.total_env_steps": 400,
        "train.eval_envs": 1, "train.eval_every_chunks": 0, "train.time_budget_s": 1e-3,
    })  # fmt: skip
    result, code = start_run(config, tmp_path / "run")
    assert code == 0 and result.budget_reached and len(result.history) == 1
    assert "eval/episode_return" in result.history[0]  # the last chunk of the budget is evaluated
    log = (tmp_path / "run" / "console.log").read_text()
    assert "time budget of 0 s reached" in log and "checkpoint 1 saved" in log
    resumed, code = resume_run(tmp_path / "run", {"train.time_budget_s": 0.0})
    assert code == 0 and not resumed.budget_reached and resumed.position.env_steps == 400


def test_policy_warmup_acts_with_the_initial_policy():
    """``train.warmup_actions: policy``: the warm-up transitions hold the (unchanged) initial
    policy's actions, not uniform ones; updates still wait for the warm-up's end."""
    config = make_config({
        "env_name": "pendulum", "agent.algorithm": "td3", "agent.batch_size": 16, "agent.actor_hidden": [8],
        "agent.critic_hidden": [8], "agent.exploration_noise": 0.0, "agent.normalize_observations": False,
        "train.num_envs": 4, "train.steps_per_chunk": 10, "train.replay_ratio": 0.25,
        "train.warmup_transitions": 120, "train.warmup_actions": "policy", "train.buffer_obs_dtype": "float32",
        "train.buffer_capacity": 1000, "train.total_env_steps": 80, "train.eval_envs": 0,
    })  # fmt: skip
    from atsd3_jax.agents.sd3.train import Trainer

    initial = jax.tree.map(lambda x: x[0], Trainer(config).init().learner)
    result = train(config, progress=_quiet)
    assert sum(r["updates"] for r in result.history) == 0
    buffer = jax.tree.map(lambda x: np.asarray(x)[0], result.state.buffer)
    policy = result.trainer.learner.policy(initial, jax.numpy.asarray(buffer.data.obs[:80]))
    np.testing.assert_allclose(buffer.data.action[:80], np.asarray(policy), atol=1e-5)


def test_observation_statistics_freeze_after_the_given_transitions():
    """``agent.freeze_obs_stats_after``: the running statistics hold the first N transitions' observations
    only (the buffer's first N), and stop moving after them; 0 keeps them updating."""
    base = {
        "env_name": "pendulum", "agent.algorithm": "td3", "agent.batch_size": 16, "agent.actor_hidden": [8],
        "agent.critic_hidden": [8], "train.num_envs": 4, "train.steps_per_chunk": 10, "train.replay_ratio": 0.25,
        "train.warmup_transitions": 40, "train.buffer_obs_dtype": "float32", "train.buffer_capacity": 1000,
        "train.total_env_steps": 120, "train.eval_envs": 0,
    }  # fmt: skip
    frozen = train(make_config({**base, "agent.freeze_obs_stats_after": 48}), progress=_quiet)
    stats = jax.tree.map(lambda x: np.asarray(x)[0], frozen.state.learner.obs_stats)
    obs = np.asarray(frozen.state.buffer.data.obs)[0, :120]
    assert int(stats.count.to_numpy()) == 48
    np.testing.assert_allclose(stats.mean, obs[:48].mean(0), rtol=1e-4, atol=1e-5)
    moving = train(make_config(base), progress=_quiet)
    moving_count = jax.tree.map(lambda x: np.asarray(x)[0], moving.state.learner.obs_stats).count
    assert int(moving_count.to_numpy()) == 120
    with pytest.raises(ValueError, match=r"agent\.freeze_obs_stats_after"):
        make_config({"agent.freeze_obs_stats_after": -1})


def test_the_evaluation_measures_the_critics_overestimation():
    """``eval/q_first`` is the critics' mean Q of each evaluation episode's first state and action,
    ``eval/discounted_return`` that episode's discounted return, stepped here again by hand."""
    from atsd3_jax.agents.sd3.train import Trainer

    # test_program_cache's small config: its compiled programs are shared
    config = make_config({"env_name": "pendulum", "agent.algorithm": "td3", "agent.actor_hidden": [16, 16],
                          "agent.critic_hidden": [16, 16], "agent.batch_size": 16, "train.num_envs": 4,
                          "train.steps_per_chunk": 10, "train.warmup_transitions": 20, "train.replay_ratio": 0.25,
                          "train.buffer_capacity": 200, "train.eval_envs": 2, "train.eval_max_steps": 20})  # fmt: skip
    trainer = Trainer(config)
    state = trainer.init()
    out = trainer.evaluate(state)
    learner = jax.tree.map(lambda x: x[0], state.learner)
    key = jax.random.fold_in(trainer.seed_keys()[0], 1)
    env_state = trainer.eval_env.reset(jax.random.split(key, 2))
    action = trainer.learner.policy(learner, env_state.obs)
    q = np.mean(np.asarray(trainer.learner.q_values(learner, env_state.obs, action)), axis=0)
    discounted = np.zeros(2)
    for t in range(20):  # the pendulum never terminates: every step counts
        env_state = trainer.eval_env.step(env_state, trainer.learner.policy(learner, env_state.obs))
        discounted += config.agent.gamma**t * np.asarray(env_state.reward)
    np.testing.assert_allclose(out["eval/q_first"][0], q.mean(), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(out["eval/discounted_return"][0], discounted.mean(), rtol=1e-4)
    np.testing.assert_allclose(out["eval/q_overestimation"][0], q.mean() - discounted.mean(), rtol=1e-4, atol=1e-4)
    assert discounted.mean() < -1.0  # a swinging-up pendulum's rewards are negative: the check is not trivial


def test_the_training_wheels_anneal_from_the_start_of_the_updates():
    """``train.assist_anneal_transitions``: the wheels' scale is 1 until the updates start, then falls
    linearly to 0 over the span and stays there; 0 keeps them at 1. It needs wheels and an off-policy
    learner, and a run's policy is loaded without either."""
    from atsd3_jax.agents.sd3.train import assist_scale
    from atsd3_jax.training.run import without_training_wheels

    wheels = {"env_name": "l2m2019", "env.model": "3d", "env.assist_damping": [0, 100, 100],
              "train.warmup_transitions": 100, "agent.batch_size": 32}  # fmt: skip
    config = make_config({**wheels, "train.assist_anneal_transitions": 400})
    assert [assist_scale(config, t) for t in (0, 100, 200, 500, 900)] == [1.0, 1.0, 0.75, 0.0, 0.0]
    assert assist_scale(make_config(wheels), 10**6) == 1.0
    for bad in ({"env_name": "l2m2019"}, {**wheels, "agent.algorithm": "ppo"}):
        with pytest.raises(ValueError, match=r"train\.assist_anneal_transitions"):
            make_config({**bad, "train.assist_anneal_transitions": 400})
    bare = without_training_wheels(config)
    assert not bare.env.assisted and bare.train.assist_anneal_transitions == 0


def test_the_eta_counts_the_update_phase_before_it_starts():
    """The progress line's ETA: chunks cost a + b x updates (``eta_seconds``); until a chunk with
    updates has been timed it counts the warm-up's cost alone and says it is a lower bound. The
    schedule's updates per chunk (``chunk_updates``) start at the first batched step past the warm-up."""
    from atsd3_jax.agents.sd3.train import chunk_updates
    from atsd3_jax.training.loop import eta_seconds

    config = make_config({"train.num_envs": 32, "train.steps_per_chunk": 50, "train.replay_ratio": 1 / 32,
                          "train.warmup_transitions": 10_000, "train.learning_starts": -1})  # fmt: skip
    # the first update at batched step ceil(10,000 / 32) = 313, in chunk 6 (steps 300-349)
    assert [chunk_updates(config, i) for i in (0, 5, 6, 7)] == [0, 0, 37, 50]
    halved = make_config({"train.num_envs": 32, "train.steps_per_chunk": 50, "train.replay_ratio": 1 / 64,
                          "train.warmup_transitions": 0, "agent.batch_size": 32})  # fmt: skip
    assert chunk_updates(halved, 3) == 25  # 1 update every 2 batched steps
    assert eta_seconds([(0, 2.0)], [0, 50, 50]) == (6.0, True)  # no update timed yet: a lower bound
    assert eta_seconds([(0, 2.0), (50, 12.0)], [50, 50]) == pytest.approx((24.0, False))  # 2 + 0.2 s x 50
    assert eta_seconds([(50, 12.0)], [0, 50]) == pytest.approx((12.0, False))  # no warm-up timed: a = 0
    assert eta_seconds([(0, 2.0)], [0, 0]) == (4.0, False)

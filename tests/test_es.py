"""Reflex walking on the MJX leg: osim-rl's planar walk, CMA-ES runs (improvement, exact resume,
checkpoints, the policy), evaluation, report and video of a reflex run, and config errors."""

import json
import shutil
from pathlib import Path

import jax
import numpy as np
import pytest

from atsd3_jax.agents import reflex
from atsd3_jax.config import OSIM_RL_INIT_POSE, load_config
from atsd3_jax.training.run import RunDir, load_policy, resume_run, start_run

ROOT = Path(__file__).resolve().parents[1]
PLANAR = ROOT / "configs" / "reflex_planar.yaml"
OPENSIM_PLANAR_DISTANCE = 14.06  # m in 10 s: osim-rl's controller, params_2D, OpenSim 4.6 (reference notes)
# A tiny CMA-ES on the planar leg from osim-rl's CMA-ES start (all parameters 1), 2 s episodes.
TINY = {"es.population": 6, "es.episodes": 1, "es.episode_seconds": 2.0, "es.sigma": 0.2,
        "train.checkpoint_every_chunks": 4}  # fmt: skip


@pytest.fixture(scope="module")
def ones_start(tmp_path_factory):
    path = tmp_path_factory.mktemp("params") / "params_2D_ones.txt"
    reflex.save_params(path, np.ones(37))
    return path


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory, ones_start):
    """8 generations of the tiny CMA-ES, checkpoints at 4 and 8."""
    config = load_config(PLANAR, {**TINY, "es.generations": 8, "es.init_params": str(ones_start)})
    path = tmp_path_factory.mktemp("cmaes") / "tiny"
    result, code = start_run(config, path)
    assert code == 0
    return path, result


@pytest.fixture(scope="module")
def planar_walk(tmp_path_factory):
    """``configs/reflex_planar.yaml`` as shipped (params_2D, no optimisation), evaluated for 10 s."""
    from atsd3_jax.analysis.evaluation import evaluate_run

    path = tmp_path_factory.mktemp("reflex") / "planar"
    _, code = start_run(load_config(PLANAR), path)
    assert code == 0
    result = evaluate_run(path, episodes=1, seconds=10.0, log=lambda *_: None)
    with np.load(path / "eval" / "rollout.npz") as f:
        record = {k: f[k] for k in f.files}
    return path, result, record


@pytest.mark.slow
def test_params_2d_walks_the_planar_leg_10_s(planar_walk):
    """osim-rl's example set-up walks 10 s in OpenSim (14.06 m); target: 10 s and within 10 %."""
    _, _, record = planar_walk
    assert record["alive"].all(), "the planar reflex walker fell"
    distance = float(record["pelvis_xy"][-1, 0, 0] - record["pelvis_xy"][0, 0, 0])
    assert abs(distance - OPENSIM_PLANAR_DISTANCE) <= 0.1 * OPENSIM_PLANAR_DISTANCE, distance
    assert np.all(record["qpos"].shape[-1] == 9)  # the planar model's own joints


@pytest.mark.slow
def test_the_planar_walk_fills_the_gait_tables(planar_walk):
    _, result, _ = planar_walk
    for leg in ("right", "left"):
        assert result["cycles"][leg] >= 5
        metrics = result["metrics"][leg]
        for joint in ("hip_flexion", "knee_flexion", "ankle_dorsiflexion"):
            assert np.isfinite(metrics[joint]["rmse_sd"]) and np.isfinite(metrics[joint]["rmse_deg"])
    assert result["basics"]["falls"] == 0


@pytest.mark.slow
def test_reflex_policy_is_stateful(planar_walk):
    path, _, _ = planar_walk
    policy = load_policy(path)
    assert policy.stateful and policy.config.agent.algorithm == "cmaes"
    np.testing.assert_allclose(policy.params, reflex.load_params("params_2D"), rtol=1e-6)
    carry = policy.initial_carry(2)
    carry, action = policy.step(carry, np.zeros((2, 339), np.float32))
    assert action.shape == (2, 22) and np.all((np.asarray(action) >= 0.01) & (np.asarray(action) <= 1.0))
    with pytest.raises(TypeError, match="keeps a state"):
        policy(np.zeros(339, np.float32))


@pytest.mark.slow
def test_report_of_a_reflex_run(planar_walk):
    from atsd3_jax.analysis.report import write_report

    path, _, _ = planar_walk
    html = write_report(path).read_text()
    assert "REFLEX_CMAES" in html and "<img" in html


@pytest.mark.slow
def test_render_a_reflex_walk(planar_walk, tmp_path):
    """The planar walker's video (the 10 s rollout program is the evaluation's, compiled once)."""
    import os

    import imageio_ffmpeg

    from atsd3_jax import cli
    from atsd3_jax.analysis import render

    backend = os.environ.get("MUJOCO_GL", "egl")
    if not render.probe_backend(backend):
        pytest.skip(f"no offscreen OpenGL here (MUJOCO_GL={backend}): {render.INSTALL_HINT}")
    path, _, _ = planar_walk
    out = tmp_path / "walk.mp4"
    assert cli.main(["render", str(path), "--seconds", "10", "--out", str(out), "--fps", "5",
                     "--width", "160", "--height", "120"]) == 0  # fmt: skip
    reader = imageio_ffmpeg.read_frames(str(out))
    assert next(reader)["size"] == (160, 120)
    frames = [np.frombuffer(f, np.uint8) for f in reader]
    assert len(frames) == 50 and frames[-1].std() > 5  # 10 s at 5 fps: it did not fall


@pytest.mark.slow
def test_cmaes_improves_on_the_planar_leg(tiny_run):
    path, _ = tiny_run
    metrics = RunDir(path).read_metrics()
    assert [m["generation"] for m in metrics] == list(range(1, 9))
    first, last = metrics[0], metrics[-3:]
    assert np.mean([m["fitness_mean"] for m in last]) > first["fitness_mean"] + 5.0
    assert metrics[-1]["fitness_best_so_far"] > first["fitness_best"] + 2.0
    assert all(np.isfinite(m[k]) for m in metrics for k in ("fitness_best", "sigma", "survival", "distance_best"))
    assert all(0.0 < m[k] < 1.0 for m in metrics for k in ("metabolic_best", "metabolic_mean"))  # per control step
    assert all(0.3 < m[k] < 10.0 for m in metrics for k in ("gait_rmse_sd_best", "gait_rmse_sd_mean"))  # in SDs
    assert all(0.0 <= m[k] < 20.0 for m in metrics for k in ("yaw_rate_rms_best", "yaw_rate_rms_mean"))  # planar: 0
    assert metrics[-1]["env_steps"] == 8 * 6 * 200
    best = np.loadtxt(path / "params_best.txt")
    assert best.shape == (37,) and np.loadtxt(path / "params_mean.txt").shape == (37,)
    np.testing.assert_allclose(load_policy(path).params, best, rtol=1e-6)
    assert sorted(int(p.name) for p in (path / "checkpoints").iterdir() if p.name.isdigit()) == [4, 8]


@pytest.mark.slow
def test_compare_and_report_of_a_cmaes_run(tiny_run, planar_walk, tmp_path):
    import shutil

    from atsd3_jax import cli
    from atsd3_jax.analysis.report import write_report

    path = tmp_path / "tiny"
    shutil.copytree(tiny_run[0], path)
    shutil.copytree(planar_walk[0] / "eval", path / "eval")  # an evaluation of the same env: no new compile
    assert cli.main(["compare", str(path), "--out", str(tmp_path / "cmp")]) == 0
    summary = json.loads((tmp_path / "cmp" / "comparison.json").read_text())
    assert "REFLEX_CMAES" in json.dumps(summary)
    html = write_report(path, log=lambda *_: None).read_text()
    assert "CMA-ES over the reflex controller" in html and "best fitness so far" in html


def test_a_slimmed_record_acts_as_its_last_checkpoint(tiny_run, tmp_path, benchmark_script):
    """``ship_record.py --slim`` on a CMA-ES record drops its checkpoints; ``load_policy`` then
    reads ``params_best.txt``: the same reflex policy as the last checkpoint's."""
    path = tmp_path / "record"
    shutil.copytree(tiny_run[0], path)
    assert benchmark_script("ship_record").slim(path) == 8 and not (path / "checkpoints").exists()
    for a, b in zip(jax.tree.leaves(load_policy(tiny_run[0]).params), jax.tree.leaves(load_policy(path).params),
                    strict=True):  # fmt: skip
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.slow
def test_resume_continues_exactly(tiny_run, tmp_path, ones_start, benchmark_script):
    """A run of 8 generations that its time budget ends after the first (with a checkpoint), then
    --resume, gives the 8 generations of one run, bit for bit; the run packed as a shipped record
    in between (metrics and log gzip'd) resumes the same."""
    full_path, _ = tiny_run
    overrides = {**TINY, "es.generations": 8, "es.init_params": str(ones_start), "train.time_budget_s": 1e-3}
    path = tmp_path / "resumed"
    result, code = start_run(load_config(PLANAR, overrides), path)
    assert code == 0 and result.budget_reached and len(result.history) == 1
    assert "time budget of 0 s reached" in (path / "console.log").read_text()
    assert benchmark_script("ship_record").pack(path) and (path / "metrics.jsonl.gz").is_file()
    assert len(RunDir(path).read_metrics()) == 1
    _, code = resume_run(path, {"train.time_budget_s": 0.0})
    assert code == 0
    keys = ("fitness_best", "fitness_mean", "sigma", "distance_best")
    resumed = [[m[k] for k in keys] for m in RunDir(path).read_metrics()]
    full = [[m[k] for k in keys] for m in RunDir(full_path).read_metrics()]
    assert resumed == full
    np.testing.assert_array_equal(np.loadtxt(path / "params_best.txt"), np.loadtxt(full_path / "params_best.txt"))
    log = (path / "console.log").read_text()
    assert not (path / "metrics.jsonl.gz").exists() and "gen    1 |" in log and "gen    8 |" in log
    meta = json.loads((path / "checkpoints" / "8" / "meta" / "metadata").read_text())
    assert meta["algorithm"] == "cmaes" and meta["position"]["chunk"] == 8


def test_the_training_wheels_scale_falls_as_the_population_walks():
    from atsd3_jax.agents.cmaes.es import next_assist_scale

    config = load_config(THREE_D, {"env.assist_damping": [0, 0, 100], "es.assist_decay": 0.5,
                                   "es.assist_advance_at": 0.75, "es.assist_floor": 0.2})  # fmt: skip
    assert next_assist_scale(1.0, 0.5, config) == 1.0  # too few walked
    assert next_assist_scale(1.0, 0.75, config) == 0.5
    assert next_assist_scale(0.5, 1.0, config) == 0.25
    assert next_assist_scale(0.25, 1.0, config) == 0.0  # 0.125 is below the floor
    assert next_assist_scale(0.0, 1.0, config) == 0.0
    fixed = load_config(THREE_D, {"env.assist_damping": [0, 0, 100]})
    assert next_assist_scale(1.0, 1.0, fixed) == 1.0  # es.assist_decay 1: no curriculum
    with pytest.raises(ValueError, match=r"es\.assist_decay"):
        load_config(THREE_D, {"es.assist_decay": 0.5})  # no wheels to lower


@pytest.mark.extended  # 86 s (a 3-D generation's compile) in a cold suite (2026-12-23); the wheels' checks stay in CI
def test_a_curriculum_run_lowers_the_wheels_restarts_its_best_and_resumes_with_its_scale(tmp_path):
    """A tiny 3-D CMA-ES with training wheels on the yaw whose every episode (0.1 s) walks: the scale
    halves after each generation (1, 0.5, 0.25, then 0 below the floor), the best-so-far restarts at
    each change, the wheels act in the rollouts (a yaw stiffness drives the yaw rate), the scale
    resumes from the checkpoint, and the run's policy acts without them."""
    overrides = {
        "es.population": 2, "es.episodes": 2, "es.episode_seconds": 0.1, "es.generations": 2, "es.sigma": 0.01,
        "es.init_params": "params_3D_cmaes", "env.assist_stiffness": [0, 0, 2000], "es.assist_decay": 0.5,
        "es.assist_advance_at": 1.0, "es.assist_floor": 0.2, "train.checkpoint_every_chunks": 1,
    }  # fmt: skip
    path = tmp_path / "wheels"
    _, code = start_run(load_config(THREE_D, overrides), path)
    assert code == 0
    _, code = resume_run(path, {"es.generations": 5})
    assert code == 0
    history = RunDir(path).read_metrics()
    assert [m["walked_full"] for m in history] == [1.0] * 5
    assert [m["assist_scale"] for m in history] == [1.0, 0.5, 0.25, 0.0, 0.0]
    for m in history[1:4]:  # the first generation at each new scale: its best is the best so far
        assert m["fitness_best_so_far"] == m["fitness_best"]
    assert history[0]["yaw_rate_rms_mean"] > 2 * history[3]["yaw_rate_rms_mean"]  # 2000 N m/rad on the yaw
    meta = json.loads((path / "checkpoints" / "5" / "meta" / "metadata").read_text())
    assert meta["assist_scale"] == 0.0
    assert "training wheels x 0.5 from generation 2" in (path / "console.log").read_text()
    policy = load_policy(path)
    assert policy.config.env.assist_stiffness == () and policy.config.env.assist_damping == ()
    assert RunDir(path).read_config().env.assist_stiffness == (0, 0, 2000)


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"es.controller": "4d"}, "es.controller"),
        ({"es.init_params": "no_such_params"}, "es.init_params"),
        ({"es.optimise": "frontal"}, "es.optimise"),  # the planar preset's controller is 2d
        ({"es.population": 1}, "es.population"),
        ({"es.fitness": "speed"}, "es.fitness"),
        ({"env.init_pose": [1.0, 2.0]}, "init_pose"),
    ],
)
def test_bad_es_configs_are_named(overrides, match):
    with pytest.raises((ValueError, TypeError, KeyError), match=match):
        load_config(PLANAR, overrides)


def test_pace_fitness_credits_travel_up_to_the_target_speed_only():
    from atsd3_jax.agents.cmaes.es import fitness_of

    config = load_config(PLANAR, {"es.fitness": "pace", "es.alive_weight": 1.0, "env.constant_target_speed": 1.4})
    alive = np.array([10.0, 10.0, 10.0, 2.0])
    stats = {"distance": np.array([14.0, 10.0, 18.0, 2.8]), "alive_s": alive, "effort": np.zeros(4),
             "metabolic": np.zeros(4), "gait_deviation": np.zeros(4), "yaw_rate_sq": np.zeros(4)}  # fmt: skip
    fitness = np.asarray(fitness_of(config, stats))
    # at the pace: 14 + 10; slower: 10 + 10; 4 m beyond the pace: 14 - 4 + 10; a fall at the pace: 2.8 + 2
    np.testing.assert_allclose(fitness, [24.0, 20.0, 20.0, 4.8], rtol=1e-6)
    distance = np.asarray(fitness_of(load_config(PLANAR, {"es.fitness": "distance"}), stats))
    np.testing.assert_allclose(distance, [24.0, 20.0, 28.0, 4.8], rtol=1e-6)


def test_effort_metabolic_gait_and_yaw_weights_are_subtracted_from_the_fitness():
    from atsd3_jax.agents.cmaes.es import fitness_of

    stats = {"distance": np.array([14.0, 14.0]), "alive_s": np.array([10.0, 10.0]), "effort": np.array([0.5, 0.5]),
             "metabolic": np.array([0.8, 0.6]), "gait_deviation": np.array([30.0, 8.0]),
             "yaw_rate_sq": np.array([4.0, 1.0])}  # fmt: skip
    config = load_config(PLANAR, {"es.fitness": "distance", "es.effort_weight": 2.0, "es.metabolic_weight": 10.0,
                                  "es.gait_weight": 0.5, "es.yaw_weight": 0.25})  # fmt: skip
    np.testing.assert_allclose(np.asarray(fitness_of(config, stats)),
                               [24.0 - 1.0 - 8.0 - 15.0 - 1.0, 24.0 - 1.0 - 6.0 - 4.0 - 0.25], rtol=1e-6)  # fmt: skip
    for key in ("es.metabolic_weight", "es.gait_weight", "es.yaw_weight"):
        with pytest.raises(ValueError, match=key.replace(".", r"\.")):
            load_config(PLANAR, {key: -1.0})


def test_gait_per_second_charges_a_fall_its_gait_over_the_whole_episode():
    from atsd3_jax.agents.cmaes.es import fitness_of

    # the same gait (4 SD^2 per second alive) on a full episode and on one that falls at 2 s
    stats = {"distance": np.array([14.0, 2.8]), "alive_s": np.array([10.0, 2.0]), "effort": np.zeros(2),
             "metabolic": np.zeros(2), "gait_deviation": np.array([40.0, 8.0]), "yaw_rate_sq": np.zeros(2)}  # fmt: skip
    overrides = {"es.fitness": "distance", "es.gait_weight": 0.5, "es.episode_seconds": 10.0}
    integral = np.asarray(fitness_of(load_config(PLANAR, overrides), stats))
    np.testing.assert_allclose(integral, [24.0 - 20.0, 4.8 - 4.0], rtol=1e-6)  # the fall pays 2 s of gait
    per_second = np.asarray(fitness_of(load_config(PLANAR, {**overrides, "es.gait_per_second": True}), stats))
    np.testing.assert_allclose(per_second, [24.0 - 20.0, 4.8 - 20.0], rtol=1e-6)  # both pay 10 s of it


def test_fixed_episodes_start_every_generation_from_the_seed_s_keys():
    from atsd3_jax.agents.cmaes.es import ReflexES

    generation_keys = jax.random.split(jax.random.PRNGKey(1), 2)  # two generations' own keys
    drawn = ReflexES(load_config(PLANAR, {**TINY, "es.episodes": 3}))
    first, second = (np.asarray(drawn.episode_keys(k)) for k in generation_keys)
    np.testing.assert_array_equal(first, np.asarray(jax.random.split(generation_keys[0], 3)))
    assert not np.array_equal(first, second)  # the default: new starts every generation
    fixed = {**TINY, "es.episodes": 3, "es.fixed_episodes": True}
    same = [
        np.asarray(ReflexES(load_config(PLANAR, {**fixed, "train.seed": s})).episode_keys(k))
        for s, k in ((0, generation_keys[0]), (0, generation_keys[1]), (1, generation_keys[0]))
    ]
    np.testing.assert_array_equal(same[0], same[1])  # the same starts whatever the generation
    assert len({tuple(k) for k in same[0].reshape(3, -1).tolist()}) == 3  # 3 different episodes
    assert not np.array_equal(same[0], same[2])  # another seed, other starts


def test_cmaes_needs_the_leg():
    with pytest.raises(ValueError, match="cmaes only with env_name l2m2019"):
        load_config(None, {"env_name": "pendulum", "agent.algorithm": "cmaes"})


def test_init_params_of_the_wrong_size_are_refused(tmp_path):
    from atsd3_jax.agents.cmaes.es import initial_params

    path = tmp_path / "short.txt"
    reflex.save_params(path, np.ones(20))
    with pytest.raises(ValueError, match="holds 20 values"):
        initial_params(load_config(PLANAR, {"es.init_params": str(path)}))
    three_d = load_config(ROOT / "configs" / "reflex_3d.yaml", {"es.init_params": "params_2D"})
    np.testing.assert_array_equal(initial_params(three_d), reflex.load_params("params_3D_init"))


def test_per_leg_parameter_sets_start_equal_and_move_on_both_legs(tmp_path):
    """``es.per_leg``: one set per leg (right, then left) from a single set or a file of two; with
    ``es.optimise: frontal`` the frontal parameters of both legs move."""
    from atsd3_jax.agents.cmaes.es import initial_params, optimised_indices

    pace = reflex.load_params("params_2D_pace")
    config = load_config(PLANAR, {"es.init_params": "params_2D_pace", "es.per_leg": True})
    np.testing.assert_array_equal(initial_params(config), np.concatenate([pace, pace]))
    np.testing.assert_array_equal(optimised_indices(config), np.arange(74))
    two = tmp_path / "two.txt"
    reflex.save_params(two, np.concatenate([pace, pace + 0.5]))
    np.testing.assert_allclose(initial_params(load_config(PLANAR, {"es.init_params": str(two), "es.per_leg": True})),
                               np.concatenate([pace, pace + 0.5]), rtol=1e-6)  # fmt: skip
    with pytest.raises(ValueError, match=r"holds 74 values.*with es\.per_leg"):
        initial_params(load_config(PLANAR, {"es.init_params": str(two)}))
    three_d = load_config(ROOT / "configs" / "reflex_3d.yaml", {"es.per_leg": True, "es.optimise": "frontal"})
    assert len(initial_params(three_d)) == 92
    np.testing.assert_array_equal(optimised_indices(three_d), [*range(37, 46), *range(83, 92)])


def test_the_steering_controller_starts_without_steering_and_can_move_its_gains_alone():
    """es.controller 3d_steer: a 46-value start (or 37, padded as for 3d) gets its six steering
    gains at 0; es.optimise steering moves those six alone, frontal the frontal nine and the six."""
    from atsd3_jax.agents.cmaes.es import initial_params, optimised_indices

    steer = load_config(ROOT / "configs" / "reflex_3d_steer.yaml")
    assert (steer.es.controller, steer.es.optimise, steer.env.model) == ("3d_steer", "steering", "3d")
    start = initial_params(steer)
    np.testing.assert_array_equal(start, np.r_[reflex.load_params("params_3D_cmaes"), np.zeros(6)])
    np.testing.assert_array_equal(optimised_indices(steer), np.arange(46, 52))
    from_2d = load_config(ROOT / "configs" / "reflex_3d_steer.yaml", {"es.init_params": "params_2D"})
    np.testing.assert_array_equal(initial_params(from_2d), np.r_[reflex.load_params("params_3D_init"), np.zeros(6)])
    frontal = load_config(ROOT / "configs" / "reflex_3d_steer.yaml", {"es.optimise": "frontal"})
    np.testing.assert_array_equal(optimised_indices(frontal), np.arange(37, 52))
    with pytest.raises(ValueError, match=r"es\.optimise"):
        load_config(ROOT / "configs" / "reflex_3d.yaml", {"es.optimise": "steering"})


def test_the_yaw_torque_controller_starts_from_a_steering_walker_with_its_four_gains_at_zero():
    """es.controller 3d_yaw: a 52-value 3d_steer start gets the four yaw-torque gains at 0 (46 values
    get all ten extension gains at 0); es.optimise steering moves the ten extension parameters."""
    from atsd3_jax.agents.cmaes.es import initial_params, optimised_indices

    yaw = load_config(ROOT / "configs" / "reflex_3d_yaw.yaml")
    assert (yaw.es.controller, yaw.es.optimise, yaw.env.model, yaw.env.assisted) == ("3d_yaw", "steering", "3d", False)
    steer_walker = reflex.load_params(ROOT / yaw.es.init_params)
    np.testing.assert_array_equal(initial_params(yaw), np.r_[steer_walker, np.zeros(4)])
    np.testing.assert_array_equal(optimised_indices(yaw), np.arange(46, 56))
    from_3d = load_config(ROOT / "configs" / "reflex_3d_yaw.yaml", {"es.init_params": "params_3D_cmaes"})
    np.testing.assert_array_equal(initial_params(from_3d), np.r_[reflex.load_params("params_3D_cmaes"), np.zeros(10)])


def test_the_phase_controller_starts_from_a_yaw_torque_walker_with_its_offsets_at_zero():
    """es.controller 3d_phase (configs/reflex_3d_phase.yaml): a 56-value 3d_yaw start gets the 55
    phase offsets at 0, es.optimise phase moves those alone, and needs that controller."""
    from atsd3_jax.agents.cmaes.es import initial_params, optimised_indices

    phase = load_config(ROOT / "configs" / "reflex_3d_phase.yaml")
    assert (phase.es.controller, phase.es.optimise, phase.env.model) == ("3d_phase", "phase", "3d")
    walker = reflex.load_params(ROOT / phase.es.init_params)
    assert walker.shape == (56,)
    np.testing.assert_array_equal(initial_params(phase), np.r_[walker, np.zeros(55)])
    np.testing.assert_array_equal(optimised_indices(phase), np.arange(56, 111))
    with pytest.raises(ValueError, match=r"es\.optimise"):
        load_config(ROOT / "configs" / "reflex_3d_phase.yaml", {"es.controller": "3d_yaw"})


def test_reflex_presets_load():
    planar = load_config(PLANAR)
    assert (planar.env.model, planar.es.controller, planar.es.init_params) == ("planar", "2d", "params_2D")
    assert planar.env.init_pose == OSIM_RL_INIT_POSE and planar.env.difficulty == 0
    three_d = load_config(ROOT / "configs" / "reflex_3d.yaml")
    assert (three_d.env.model, three_d.es.controller, three_d.env.init_qpos_noise) == ("3d", "3d", 0.02)
    assert three_d.agent.variant == "REFLEX_CMAES"


THREE_D = ROOT / "configs" / "reflex_3d.yaml"
THREE_D_PARAMS = "params_3D_cmaes"  # the best 3-D set CMA-ES has found (benchmarks/HISTORY.md, section 8)
THREE_D_XFAIL = (
    "measured: the best set of 512 CMA-ES generations (100 min, benchmarks/HISTORY.md section 8) walks 10 s "
    "in 0 of 16 episodes (4.2 s mean survival, 1.01 m/s); target: >= 90 % of 16 episodes at 1.2-1.5 m/s"
)


@pytest.mark.extended  # a target on a shipped parameter set, as tests/test_targets.py's (70 s cold)
@pytest.mark.xfail(strict=True, reason=THREE_D_XFAIL)
def test_a_3d_parameter_set_walks_10_s_at_1_2_to_1_5_m_s():
    """Issue 13's 3-D target: 10 s without falling in >= 90 % of 16 episodes (init_qpos_noise 0.02),
    at 1.2-1.5 m/s."""
    import jax

    from atsd3_jax.agents.cmaes.es import ReflexES

    config = load_config(THREE_D, {"es.init_params": THREE_D_PARAMS, "es.generations": 0})
    assert config.env.init_qpos_noise == 0.02
    es = ReflexES(config)
    params = es.start[None]
    stats = jax.jit(es.evaluate)(params, jax.random.split(jax.random.PRNGKey(123), 16))
    walked = np.asarray(stats["walked_full"])[0]
    speed = np.asarray(stats["speed"])[0]
    assert walked.mean() >= 0.9, f"walked 10 s in {walked.sum()} of 16 episodes"
    assert np.all((speed[walked] >= 1.2) & (speed[walked] <= 1.5)), speed[walked]


@pytest.mark.slow
def test_excitation_noise_is_common_to_the_candidates_and_topples_params_2d():
    """``es.excitation_noise`` with ``es.noise_free_episodes: 1``, in one compiled rollout: candidates
    that share an episode key share its noise; each candidate's first episode is noise-free, and there
    params_2D walks its 2 s; at std 0.05 it falls within 2 s (benchmarks/reflex_sensitivity.py)."""
    import jax
    import jax.numpy as jnp

    from atsd3_jax.agents.cmaes.es import ReflexES

    params = jnp.asarray(reflex.load_params("params_2D"), jnp.float32)
    keys = jax.random.split(jax.random.PRNGKey(0), 2)
    mixed = ReflexES(load_config(PLANAR, {"es.excitation_noise": 0.05, "es.episode_seconds": 2.0, "es.episodes": 2,
                                          "es.noise_free_episodes": 1}))  # fmt: skip
    stats = jax.jit(mixed.evaluate)(jnp.stack([params, params]), keys)  # [2 candidates, 2 episodes]
    alive = np.asarray(stats["alive_s"])
    np.testing.assert_array_equal(alive[0], alive[1])  # the same keys: the same noise
    assert alive[0, 0] == pytest.approx(2.0) and alive[0, 1] < 2.0  # noise-free, then noisy
    # the noise-free walk's metabolic integral: the env's per-step proxy (0.05-0.1 while walking) x 2 s
    per_step = np.asarray(stats["metabolic"][:, 0] / stats["alive_s"][:, 0])
    assert np.all((per_step > 0.02) & (per_step < 0.2)), per_step
    # the gait deviation's integral: params_2D's joints are 1-2.5 SD from the normative curves
    rmse = np.sqrt(np.asarray(stats["gait_deviation"][:, 0] / stats["alive_s"][:, 0]))
    assert np.all((rmse > 0.8) & (rmse < 3.0)), rmse


def test_an_exploded_step_ends_the_episode_and_counts_nothing():
    """CMA-ES's rollout (``es.rollout_stats``) on a stand-in env whose integration explodes at step
    3 (speeds of 1e6 and a gait deviation of 1e9, all finite): the episode ends there, as a fall,
    and none of its integrals (return, gait, yaw, metabolic) takes anything from that step."""
    from types import SimpleNamespace
    from typing import NamedTuple

    import jax.numpy as jnp

    from atsd3_jax.agents.cmaes.es import YAW_RATE, rollout_stats
    from envs.mjx_env import State

    dt = 0.01

    class Data(NamedTuple):
        qpos: jax.Array
        qvel: jax.Array

    class Explodes:
        mj_model = SimpleNamespace(jnt_qposadr=[0], joint=lambda name: SimpleNamespace(id=0))

        def __init__(self):
            self.dt = dt

        def reset(self, rng):
            data = Data(jnp.zeros(2), jnp.zeros(2))
            zero = jnp.zeros(())
            return State(data, jnp.zeros(YAW_RATE + 1), zero, zero,
                         {"metabolic": zero, "gait_deviation": zero}, {"t": zero, "truncation": zero})  # fmt: skip

        def step(self, state, action):
            t = state.info["t"] + 1
            boom = t == 3
            data = Data(jnp.stack([t, 0.0]), jnp.where(boom, 1e6, 1.0) * jnp.ones(2))
            obs = jnp.zeros(YAW_RATE + 1).at[YAW_RATE].set(jnp.where(boom, 1e5, 1.0))
            big = jnp.where(boom, 1e9, 1.0)
            return State(data, obs, big, jnp.zeros(()), {"metabolic": big, "gait_deviation": big},
                         {"t": t, "truncation": jnp.zeros(())})  # fmt: skip

    controller = SimpleNamespace(init=lambda p: jnp.zeros(()), step=lambda c, obs: (c, jnp.zeros(22)))
    run = jax.jit(rollout_stats(Explodes(), controller, steps=10))
    stats = jax.device_get(run(jnp.zeros((2, 1)), jax.random.split(jax.random.PRNGKey(0), 2)))
    for name, per_step in (("return", 1.0), ("gait_deviation", dt), ("metabolic", dt), ("yaw_rate_sq", dt)):
        np.testing.assert_allclose(stats[name], [2 * per_step] * 2, rtol=1e-6, err_msg=name)
    np.testing.assert_array_equal(stats["walked_full"], [False, False])
    np.testing.assert_allclose(stats["distance"], [2.0, 2.0])  # the last stable step's
    np.testing.assert_allclose(stats["alive_s"], [3 * dt] * 2)  # ended on the step it exploded

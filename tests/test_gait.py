"""Gait-cycle segmentation and the normative comparison on synthetic trajectories with known answers."""

import json

import numpy as np
import pytest

from atsd3_jax.analysis import compare, figures, gait
from envs.gait_reward import JOINTS, load_normative

DT = 0.01


def square_contact(steps: int, period: float, first_strike: float, stance: float = 0.6) -> np.ndarray:
    """Contact [steps] of one foot: on for ``stance`` of each cycle, strikes at first_strike + k period."""
    i, first, n = np.arange(steps), round(first_strike / DT), round(period / DT)  # in samples, exactly
    return (i >= first) & (np.mod(i - first, n) < round(stance * n))


def synthetic_record(episodes=2, seconds=8.0, period=1.0, offset=0.23, curve=None, noise=0.0, seed=0):
    """A record as evaluation.record_rollout gives it: both legs walk with ``period``, the left half a
    cycle after the right; every joint angle follows ``curve(pct)`` [51] (deg) of its own leg's phase."""
    rng = np.random.default_rng(seed)
    steps = round(seconds / DT)
    t = np.arange(steps) * DT
    contact = np.zeros((steps, episodes, 2), bool)
    angles = np.zeros((steps, episodes, 2, 4))
    for leg, extra in enumerate((0.0, period / 2)):
        first = offset + extra
        contact[:, :, leg] = square_contact(steps, period, first)[:, None]
        pct = 100.0 * np.mod((t - first) / period, 1.0)
        for j in range(4):
            angles[:, :, leg, j] = curve(pct, j)[:, None]
    angles += noise * rng.standard_normal(angles.shape)
    speed = 1.2
    pelvis = np.stack([speed * t, np.zeros(steps)], -1)[:, None].repeat(episodes, 1)
    heels = np.zeros((steps, episodes, 2, 2))
    heels[..., 0, 0], heels[..., 1, 0] = pelvis[..., 0] + 0.3, pelvis[..., 0] - 0.3  # heels 0.6 m apart
    return {
        "angles": angles,
        "contact": contact,
        "alive": np.ones((steps, episodes), bool),
        "activation": np.full((steps, episodes, 22), 0.2),
        "pelvis_xy": pelvis,
        "pelvis_velocity": np.broadcast_to([speed, 0.0], (steps, episodes, 2)).copy(),
        "target_velocity": np.broadcast_to([1.4, 0.0], (steps, episodes, 2)).copy(),
        "heel_xy": heels,
    }


def sine(amplitude=20.0, phase=0.7):
    return lambda pct, j: amplitude * np.sin(2 * np.pi * pct / 100.0 + phase + j)


def test_heel_strikes_are_rising_edges_after_a_real_swing():
    c = np.zeros(100, bool)
    c[10:40] = c[60:90] = True
    c[25] = False  # a one-sample dropout mid-stance is not a new strike
    assert gait.heel_strikes(c, DT, min_swing_s=0.05).tolist() == [60]  # the first contact has no swing before it
    assert gait.heel_strikes(c, DT, min_swing_s=0.0).tolist() == [26, 60]


def test_sine_gait_with_a_known_phase_offset_is_recovered():
    record = synthetic_record(curve=sine(), offset=0.23)
    seg = gait.segment(record["contact"], record["alive"], DT)
    right = [c for c in seg.cycles if c.leg == 0 and c.episode == 0]
    # strikes at 0.23 + k (right): cycles start at samples 23, 123, ...; the first contact at 0.23 s has
    # no swing before it, so the first kept cycle starts at 123
    assert [c.start for c in right] == [123, 223, 323, 423, 523, 623]
    assert all(c.duration_s == pytest.approx(1.0) and c.stance_fraction == pytest.approx(0.6) for c in right)
    curves = gait.cycle_curves(record["angles"], seg.cycles)
    expected = np.stack([sine()(gait.PCT, j) for j in range(4)], -1)
    np.testing.assert_allclose(curves.mean(0), expected, atol=0.05)  # linear resampling of 100 samples/cycle


def test_noise_averages_out_and_shows_in_the_spread():
    record = synthetic_record(episodes=8, curve=sine(), noise=2.0)
    seg = gait.segment(record["contact"], record["alive"], DT)
    curves = gait.cycle_curves(record["angles"], seg.cycles)
    expected = np.stack([sine()(gait.PCT, j) for j in range(4)], -1)
    n = len(curves)
    assert n == 8 * 2 * 6
    assert np.abs(curves.mean(0) - expected).max() < 5 * 2.0 / np.sqrt(n)
    assert curves.std(0).mean() == pytest.approx(2.0, rel=0.15)


def test_a_missing_step_and_a_fall_drop_their_cycles():
    record = synthetic_record(episodes=2, curve=sine())
    record["contact"][383:423, 0, 0] = True  # episode 0, right foot: no swing, so the strike at 4.23 s is missed
    record["alive"][650:, 1] = False  # episode 1 falls at 6.5 s
    seg = gait.segment(record["contact"], record["alive"], DT)
    right0 = [(c.start, c.end) for c in seg.cycles if c.leg == 0 and c.episode == 0]
    assert right0 == [(123, 223), (223, 323), (523, 623), (623, 723)]  # the merged 2 s cycle is irregular
    assert seg.dropped["irregular"] == 1 and seg.dropped["duration"] == 0
    right1 = [c.end for c in seg.cycles if c.leg == 0 and c.episode == 1]
    assert right1 == [223, 323, 423, 523, 623]  # the cycle that the fall at 650 cuts (623-723) is gone
    assert all(c.duration_s == pytest.approx(1.0) for c in seg.cycles)


def test_metrics_on_the_normative_curve_itself_are_zero_and_scale_in_sd_units():
    norm = load_normative("free")
    for k in range(4):
        m = gait.compare(norm.mean[k], norm.mean[k], norm.sd[k])
        assert m == {"rmse_deg": 0.0, "mae_deg": 0.0, "rmse_sd": 0.0, "mae_sd": 0.0, "within_1sd": 1.0}
        half = gait.compare(norm.mean[k] + 0.5 * norm.sd[k], norm.mean[k], norm.sd[k])
        assert half["rmse_sd"] == pytest.approx(0.5) and half["mae_sd"] == pytest.approx(0.5)
        assert half["within_1sd"] == 1.0 and half["mae_deg"] == pytest.approx(0.5 * norm.sd[k].mean())
        out = gait.compare(norm.mean[k] - 2 * norm.sd[k], norm.mean[k], norm.sd[k])
        assert out["rmse_sd"] == pytest.approx(2.0) and out["within_1sd"] == 0.0
        assert out["rmse_deg"] == pytest.approx(np.sqrt(np.mean((2 * norm.sd[k]) ** 2)))


def normative_curve(norm):
    return lambda pct, j: np.interp(pct, norm.pct, norm.mean[j])


def test_a_gait_that_follows_the_normative_curves_scores_zero_and_its_basics_are_right():
    norm = load_normative("free")
    record = synthetic_record(episodes=3, period=1.1, curve=normative_curve(norm))
    analysis = gait.analyse(record, DT, norm, "free")
    for leg in ("right", "left", "both"):
        for joint in JOINTS:
            m = analysis.legs[leg]["metrics"][joint]
            assert m["rmse_sd"] < 0.05 and m["within_1sd"] == 1.0, (leg, joint, m)
    b = analysis.basics
    assert b["cadence_steps_per_min"] == pytest.approx(120 / 1.1)
    assert b["stride_time_s"] == pytest.approx(1.1) and b["stance_fraction"] == pytest.approx(0.6, abs=0.01)
    assert b["stride_length_m"] == pytest.approx(1.2 * 1.1) and b["step_length_m"] == pytest.approx(0.6)
    assert b["walking_speed_mps"] == pytest.approx(1.2) and b["speed_ratio"] == pytest.approx(1.2 / 1.4)
    assert b["falls"] == 0 and b["survival_s_mean"] == pytest.approx(8.0)
    assert b["distance_m_mean"] == pytest.approx(1.2 * (8.0 - DT))  # to the last sample
    fallen = {**record, "alive": record["alive"].copy()}
    fallen["alive"][round(2.0 / DT) :, 0] = False  # the first episode falls after 2 s
    travelled = gait.analyse(fallen, DT, norm, "free").basics
    assert travelled["falls"] == 1 and travelled["distance_m_mean"] == pytest.approx(1.2 * (16.0 - 3 * DT + 2.0) / 3)
    diverged = {k: np.array(v, np.float64) if v.dtype != bool else v.copy() for k, v in fallen.items()}
    for key in ("pelvis_velocity", "target_velocity", "pelvis_xy", "heel_xy", "angles", "activation"):
        diverged[key][round(2.5 / DT) :, 0] = np.nan  # a fallen leg's simulation diverging after the fall
    diverged["metabolic"] = np.where(fallen["alive"], 0.3, np.nan)
    after = gait.analyse(diverged, DT, norm, "free").basics
    assert after["walking_speed_mps"] == pytest.approx(travelled["walking_speed_mps"])
    assert after["distance_m_mean"] == pytest.approx(travelled["distance_m_mean"])
    assert after["metabolic_proxy"] == pytest.approx(0.3) and np.isfinite(after["forward_speed_mps"])
    assert analysis.activation["right"].shape == (51, 11)
    data = json.loads(json.dumps(analysis.to_json()))  # JSON-clean
    table = gait.format_table(data)
    assert "Hip Ad/Abduction" in table and "RMSE (SD)" in table and "cadence 109 steps/min" in table


def test_the_cycle_rmse_is_the_evaluations_rmse_averaged_over_the_joints_the_leg_moves():
    """``cycle_rmse_sd`` (train.best_by: gait) is the mean over the moved joints of the RMSE (SD) of
    both legs' mean cycle that ``analyse`` reports; the planar leg's locked hip adduction is left
    out; NaN without a complete cycle."""
    norm = load_normative("free")
    offsets = np.array([0.5, 3.0, 1.0, 2.0])  # SDs off the normative mean, per joint (JOINTS order)

    def shifted(pct, j):
        return np.interp(pct, norm.pct, norm.mean[j] + offsets[j] * norm.sd[j])

    record = synthetic_record(episodes=2, period=1.1, curve=shifted)
    both = gait.analyse(record, DT, norm, "free").legs["both"]["metrics"]
    args = (record["angles"], record["contact"], record["alive"], DT, norm)
    assert gait.moved_joints("3d") == gait.TABLE_JOINTS
    assert gait.moved_joints("planar") == ("hip_flexion", "knee_flexion", "ankle_dorsiflexion")
    for model, expected in (("3d", np.mean(offsets)), ("planar", np.mean(offsets[[0, 2, 3]]))):
        joints = gait.moved_joints(model)
        score = gait.cycle_rmse_sd(*args, joints)
        assert score == pytest.approx(np.mean([both[j]["rmse_sd"] for j in joints]))
        assert score == pytest.approx(expected, abs=0.02)
    short = synthetic_record(episodes=1, seconds=0.5, curve=shifted)
    assert np.isnan(gait.cycle_rmse_sd(short["angles"], short["contact"], short["alive"], DT, norm))


def test_no_cycles_gives_empty_metrics_not_an_error():
    norm = load_normative("free")
    record = synthetic_record(episodes=1, seconds=0.5, curve=sine())
    analysis = gait.analyse(record, DT, norm, "free")
    assert analysis.legs["both"]["cycles"] == 0 and analysis.legs["both"]["metrics"] is None
    assert analysis.basics["cadence_steps_per_min"] is None
    assert "-" in gait.format_table(analysis)


def test_figure_functions_write_png_and_svg(tmp_path):
    norm = load_normative("free")
    data = gait.analyse(synthetic_record(curve=normative_curve(norm), noise=1.0), DT, norm, "free").to_json()
    paths = figures.joint_cycles(data, tmp_path / "joints") + figures.muscle_patterns(data, tmp_path / "muscles")
    paths += figures.joint_cycles_compared({"walker": data, "adjusted": data}, tmp_path / "compared")
    with pytest.raises(ValueError, match="1 to 4 gaits, got 5"):
        figures.joint_cycles_compared({str(k): data for k in range(5)}, tmp_path / "five")
    curves = [figures.Curve("A", {"env_steps": np.arange(5.0), "episodes": np.arange(5.0), "wall_s": np.arange(5.0)},
                            np.arange(5.0) + s) for s in range(3)]  # fmt: skip
    paths += figures.learning_curves({"A": curves}, "episodes", tmp_path / "curve")
    records = [{"env_steps": i, "reward/alive": 0.1, "reward/gait_G": -0.01 * i} for i in range(4)]
    paths += figures.reward_terms(records, tmp_path / "terms")
    chunks = [{"env_steps": i, "eval/q_first": 5.0 + i, "eval/discounted_return": 4.0, "learner/actor_step": 0.01}
              for i in range(4)]  # fmt: skip
    paths += figures.learner_diagnostics(chunks, tmp_path / "diagnostics")
    assert figures.learner_diagnostics(records, tmp_path / "none") is None  # no learner metrics: no figure
    assert sorted(p.name for p in paths) == sorted(f"{n}.{x}" for n in ("joints", "muscles", "compared", "curve",
                                                   "terms", "diagnostics") for x in ("png", "svg"))  # fmt: skip
    assert all(p.stat().st_size > 1000 for p in paths)


def test_band_is_the_mean_and_sd_over_seeds_on_a_common_grid():
    x = {"env_steps": np.array([0.0, 10.0, 20.0])}
    curves = [figures.Curve("A", x, np.array([0.0, 1.0, 2.0])), figures.Curve("A", x, np.array([2.0, 3.0, 4.0]))]
    grid, mean, sd = figures.band(curves, "env_steps", points=3)
    np.testing.assert_allclose(grid, [0, 10, 20])
    np.testing.assert_allclose(mean, [1, 2, 3])
    np.testing.assert_allclose(sd, [1, 1, 1])


def _fake_run(path, variant_overrides, seeds, returns):
    from atsd3_jax import config as config_lib
    from atsd3_jax.training.run import RunDir

    config = config_lib.make_config({"env_name": "pendulum", "train.num_seeds": seeds, **variant_overrides})
    run = RunDir.create(path, config)
    for i, per_seed in enumerate(returns):
        record = {"chunk": i + 1, "env_steps": 100 * (i + 1), "episodes_total": 2.0 * (i + 1), "wall_s": 10.0 * i,
                  "sps": 50.0, "episode_return_mean": float(np.mean(per_seed)),
                  "episode_return_mean_per_seed": per_seed}  # fmt: skip
        if i % 2 == 1:
            record["eval/episode_return"] = float(np.mean(per_seed))
            record["eval/episode_return_per_seed"] = per_seed
        run.append_metrics(record)
    run.close()


def test_compare_pools_seeds_per_variant_and_writes_fig8(tmp_path):
    _fake_run(tmp_path / "sd3_a", {}, 2, [[0.0, 2.0], [1.0, 3.0], [2.0, 4.0], [3.0, 5.0]])
    _fake_run(tmp_path / "sd3_b", {}, 1, [[10.0], [11.0], [12.0], [13.0]])
    _fake_run(tmp_path / "td3", {"agent.algorithm": "td3"}, 1, [[-1.0], [-1.0], [-1.0], [-1.0]])
    result = compare.compare_runs([tmp_path / n for n in ("sd3_a", "sd3_b", "td3")], tmp_path / "out", smooth=1,
                                  log=lambda *_: None)  # fmt: skip
    s = result["summary"]
    assert set(s) == {"SD3", "TD3"} and s["SD3"]["seeds"] == 3 and s["TD3"]["seeds"] == 1
    finals = [np.mean([0, 1, 2, 3]), np.mean([2, 3, 4, 5]), np.mean([10, 11, 12, 13])]  # last 5 points (all 4)
    assert s["SD3"]["final_train_return"]["mean"] == pytest.approx(np.mean(finals))
    assert s["SD3"]["final_train_return"]["sd"] == pytest.approx(np.std(finals))
    assert s["SD3"]["final_eval_return"]["mean"] == pytest.approx(np.mean([3.0, 5.0, 13.0]))
    names = {p.split("/")[-1] for p in result["figures"]}
    for stem in ("train_return_vs_episodes", "train_return_vs_env_steps", "train_return_vs_wall_s",
                 "eval_return_vs_env_steps", "eval_return_vs_wall_s"):  # fmt: skip
        assert {f"{stem}.png", f"{stem}.svg"} <= names
    assert json.loads((tmp_path / "out" / "comparison.json").read_text())["summary"]["TD3"]["seeds"] == 1
    with pytest.raises(ValueError, match="--label given 1 times for 2 runs"):
        compare.group_runs([tmp_path / "sd3_a", tmp_path / "td3"], ["x"])


def test_the_legs_mean_does_not_let_opposite_errors_of_the_two_legs_cancel():
    """Both legs offset from the normative curve by the same degrees, the right above and the left
    below: each leg's RMSE is about 1 SD and so is the mean of the legs' figures, while the pooled
    mean cycle ("both") is on the curve; the table prints the legs' mean as its last block."""
    norm = load_normative("free")
    record = synthetic_record(episodes=2, period=1.1, curve=lambda pct, j: np.interp(pct, norm.pct, norm.mean[j]))
    for leg, sign in ((0, 1.0), (1, -1.0)):
        record["angles"][:, :, leg, :] += sign * 2.0 * np.interp(50.0, norm.pct, norm.sd[1])  # deg
    data = json.loads(json.dumps(gait.analyse(record, DT, norm, "free").to_json()))
    joint = "hip_flexion"
    right, left = data["metrics"]["right"][joint]["rmse_sd"], data["metrics"]["left"][joint]["rmse_sd"]
    assert right > 0.9 and left > 0.9  # about 2 SD of hip flexion, in degrees, on every joint
    assert data["metrics"]["both"][joint]["rmse_sd"] < 0.3  # the pooled figure hides the asymmetry
    assert data["metrics_legs_mean"][joint]["rmse_sd"] == pytest.approx((right + left) / 2)
    rows = [r for r in gait.table_rows(data) if r["leg"] == "legs_mean" and r["key"] == "rmse_sd"]
    assert rows[0]["values"][joint] == pytest.approx((right + left) / 2)
    assert rows[0]["cycles"] == data["cycles"]["right"] + data["cycles"]["left"]
    assert gait.format_table(data).split("\n\n")[-2].startswith("mean of the two legs' figures")
    assert gait.legs_mean_metrics(data["metrics"]["right"], None) is None

"""benchmarks/check_records.py on made-up record directories: targets not met are reported, not
failed; a missing or malformed record file is exit 1 naming it. (The committed records themselves
are not tests of behaviour: `python benchmarks/check_records.py` prints them against their targets.)"""

import gzip
import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "check_records.py"


def _records(root: Path, sd3_vs_torch: float = 2.5) -> Path:
    """A complete set of records, every target met except SD3's 5x (at ``sd3_vs_torch``)."""
    (root / "comparison").mkdir(parents=True)
    files = {
        "env_speed.json": {"mjx_env_steps_per_s": 2000.0},
        "learner_speed.json": {
            "sd3_updates_per_s": 15.0,
            "td3_updates_per_s": 90.0,
            "ddpg_updates_per_s": 120.0,
            "torch_sd3_updates_per_s": 6.0,
            "sd3_vs_torch": sd3_vs_torch,
            "chunk": {"buffer_gib": 6.76, "env_steps_per_s": 310.0, "compile_s": 80.0},
        },
        "learner_speed_at_sd3.json": {"at_sd3_vs_sd3": 0.8},
        "time_to_first_chunk.json": {  # warm met, cold not (95 s > 90 s)
            "warm": {"time_to_first_chunk_s": 7.0},
            "cold": {"time_to_first_chunk_s": 95.0},
            "policy": {
                "warm": {
                    "load_policy_s": 2.0,
                    "load_policy_process_s": 3.0,
                    "evaluate_start_s": 4.0,
                    "evaluate_command_s": 4.5,
                }
            },
        },
    }
    names = ("AT_SD3", "SD3_AE", "SD3", "TD3", "DDPG", "PPO")
    summary = {n: {"seeds": 3, "env_steps_per_seed": 81_920 if n == "PPO" else 64_000} for n in names}
    files["comparison/comparison.json"] = {"summary": summary}
    files["comparison/gait_summary.json"] = {n: {"seeds": 3, "episodes_per_seed": 8} for n in names}
    joints = ("hip_adduction", "hip_flexion", "knee_flexion", "ankle_dorsiflexion")
    basics = {"episodes": 16, "falls": 16, "survival_s_mean": 1.5, "walking_speed_mps": 1.3, "target_speed_mps": 1.4}
    for run, rmse in (("gait_adjust/modulation", 1.0), ("reflex/planar_pace", 1.2)):
        (root / run).mkdir(parents=True)
        metrics = {"both": {j: {"rmse_sd": rmse} for j in joints}}
        files[f"{run}/gait_metrics.json"] = {"basics": basics, "metrics": metrics}
    (root / "paper_mode/at_sd3_dagger_freeze").mkdir(parents=True)
    paper_basics = {**basics, "survival_s_mean": 1.62, "forward_speed_mps": 1.36}
    files["paper_mode/at_sd3_dagger_freeze/gait_metrics.json"] = {"basics": paper_basics, "metrics": {}}
    for run, falls, ankle in (("patients/exo_weak_plantarflexors", 1, 0.6),
                              ("patients/unassisted_weak_plantarflexors", 16, 1.5)):  # fmt: skip
        (root / run).mkdir(parents=True)
        metrics = {"both": {j: {"rmse_sd": ankle} for j in joints}}
        files[f"{run}/gait_metrics.json"] = {"basics": {**basics, "falls": falls}, "metrics": metrics}
    for run, metabolic, speed, rmse in (("patients/exo_hip_healthy", 0.06, 1.35, 1.0),
                                        ("patients/unassisted_healthy", 0.08, 1.4, 1.1),
                                        ("patients/exo_hip_coadapt", 0.0468, 1.34, 1.0),
                                        ("patients/exo_hip_coadapt_unassisted", 0.0439, 1.36, 1.0)):  # fmt: skip
        (root / run).mkdir(parents=True)
        metrics = {"both": {j: {"rmse_sd": rmse} for j in joints}}
        hip_basics = {**basics, "falls": 0, "metabolic_proxy": metabolic, "walking_speed_mps": speed}
        files[f"{run}/gait_metrics.json"] = {"basics": hip_basics, "metrics": metrics}
    for run, falls, index in (("patients/exo_hemiparetic_right", 3, 0.04), ("reflex/hemiparetic_right", 6, 0.2)):
        (root / run).mkdir(parents=True)
        hemi_basics = {**basics, "falls": falls, "step_length_symmetry_index": index}
        files[f"{run}/gait_metrics.json"] = {"basics": hemi_basics, "metrics": {}}
    for run, falls, rmse in (("walk3d", 2, 2.9), ("reflex/walk3d_stage2", 2, 2.9), ("adjust3d", 1, 1.2)):
        (root / run).mkdir(parents=True)  # the 3-D adjustment met: 0.41x its base walker
        metrics = {"both": {j: {"rmse_sd": rmse} for j in joints}}
        files[f"{run}/gait_metrics.json"] = {"basics": {**basics, "falls": falls, "survival_s_mean": 9.49,
                                                        "walking_speed_mps": 1.23}, "metrics": metrics}  # fmt: skip
    (root / "reflex/walk3d_route").mkdir(parents=True)  # found within the 3 h, one episode short
    route_basics = {**basics, "falls": 2, "survival_s_mean": 9.24, "walking_speed_mps": 1.28}
    files["reflex/walk3d_route/gait_metrics.json"] = {"basics": route_basics, "metrics": {}}
    (root / "reflex/r3d_wheels_yaw").mkdir(parents=True)
    files["reflex/r3d_wheels_yaw/route.json"] = {
        "clock_min": {"to_15_of_16": 105.5, "to_15_of_16_with_params_3D_cmaes_search": 205.5}
    }
    (root / "paper_mode/hold").mkdir(parents=True)  # a 3 h run whose third-last evaluation falls short
    hold = [(1.0, 0, 600.0), (10.0, 0, 1200.0), (1.5, 1, 1800.0), (8.0, 0, 2400.0), (4.0, 0, 9000.0),
            (7.9, 0, 10000.0), (7.88, 0, 10790.0)]  # fmt: skip
    evaluations = {"evaluations": [{"survival_s_mean": s, "rollback_seeds": back, "wall_s": wall}
                                   for s, back, wall in hold]}  # fmt: skip
    (root / "paper_mode/hold/evaluations.json.gz").write_bytes(gzip.compress(json.dumps(evaluations).encode()))
    files["learner_speed_bound.json"] = {"sd3_of_bound": 0.66, "at_sd3_of_bound": 0.71, "sd3_vs_torch": 2.6,
                                         "matmul_bound_flop_per_s": 1.25e11}  # fmt: skip
    for name, value in files.items():
        (root / name).write_text(json.dumps(value))
    for stem in ("train_return_vs_episodes", "eval_return_vs_env_steps", "eval_return_vs_wall_s"):
        (root / "comparison" / f"{stem}.png").write_bytes(b"figure")
    return root


def _run(root: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(SCRIPT), "--results", str(root)], capture_output=True, text=True, timeout=60
    )


def test_a_target_not_met_is_reported_with_its_reason_and_exit_0(tmp_path):
    root = _records(tmp_path / "results")
    before = sorted(p.relative_to(root) for p in root.rglob("*"))
    done = _run(root)
    assert done.returncode == 0, done.stderr
    lines = {line.split(" | ")[0].strip("| "): line for line in done.stdout.splitlines() if "issue" in line}
    sd3 = next(line for line in done.stdout.splitlines() if "5x the PyTorch peer" in line)
    assert "2.50x" in sd3 and "no (not met)" in sd3 and "matmul-bound" in sd3
    assert lines["env_speed.json"].endswith("| yes |") and "10 of 19 targets met" in done.stdout
    walk3d = next(line for line in done.stdout.splitlines() if "issue 31" in line)
    assert "14 of 16 walk 10 s, 9.49 s mean survival, 1.23 m/s" in walk3d and "no (not met)" in walk3d
    route = next(line for line in done.stdout.splitlines() if "within 3 h of CMA-ES" in line)
    assert "14 of 16 walk 10 s at 1.28 m/s after 105.5 min of CMA-ES from params_3D_cmaes (205.5" in route
    assert "no (not met)" in route
    adjust3d = next(line for line in done.stdout.splitlines() if "issue 33" in line)
    assert "15 of 16 walk 10 s at 1.23 m/s, RMSE / the 3-D walker's: hip ad/abduction 0.41" in adjust3d
    assert adjust3d.endswith("| yes |")
    bound = next(line for line in done.stdout.splitlines() if "matmul bound" in line)
    assert "SD3 66%, AT_SD3 71% of 125 GFLOP/s; 2.60x PyTorch" in bound and "no (not met)" in bound
    hold = next(line for line in done.stdout.splitlines() if "3 h run each" in line)
    assert "last three 4.00 / 7.90 / 7.88 s after 3.00 h; 3 of 5 evaluations >= 5 s" in hold
    assert "from the first rollback on (1 rollback)" in hold and hold.endswith("| no (not met) |")
    paper = next(line for line in done.stdout.splitlines() if "(paper mode)" in line)
    assert "survival 1.62 s mean over 16 episodes (0% walk 10 s), 1.36 m/s forward" in paper
    assert "no (not met)" in paper
    exo = next(line for line in done.stdout.splitlines() if "issue 15" in line)
    assert "94% of 16 walk 10 s (unassisted 0%), ankle RMSE 0.60 SD = 0.40x unassisted" in exo
    assert exo.endswith("| yes |")
    hip = next(line for line in done.stdout.splitlines() if "hip exoskeleton" in line)
    assert "0.0600 per step (-25.0% against unassisted), speed -0.05 m/s, RMSE / unassisted 0.91-0.91" in hip
    assert hip.endswith("| yes |")
    coadapt = next(line for line in done.stdout.splitlines() if "wearer adapted" in line)
    assert "0.0468 per step (+6.6% against unassisted), speed -0.02 m/s" in coadapt and "no (not met)" in coadapt
    hemi = next(line for line in done.stdout.splitlines() if "hemiparetic_right with" in line)
    assert "symmetry index 4.0% against 20.0% unassisted (0.20x), 81% of 16 walk 10 s (unassisted 62%)" in hemi
    assert hemi.endswith("| yes |")
    start = next(line for line in done.stdout.splitlines() if "first progress line" in line)
    assert "warm 7.0 s, cold 95.0 s" in start and "no (not met)" in start
    policy = next(line for line in done.stdout.splitlines() if "load_policy and the start" in line)
    assert policy.endswith("| yes |")
    assert sorted(p.relative_to(root) for p in root.rglob("*")) == before  # writes nothing


def test_a_missing_or_malformed_record_is_exit_1_naming_it(tmp_path):
    root = _records(tmp_path / "missing")
    (root / "learner_speed_at_sd3.json").unlink()
    done = _run(root)
    assert done.returncode == 1 and "missing record file" in done.stderr
    assert str(root / "learner_speed_at_sd3.json") in done.stderr

    root = _records(tmp_path / "malformed")
    (root / "env_speed.json").write_text("{not json")
    (root / "comparison" / "comparison.json").write_text(json.dumps({"no_summary": {}}))
    done = _run(root)
    assert done.returncode == 1
    assert f"malformed record file {root / 'env_speed.json'}" in done.stderr
    assert f"malformed record file {root / 'comparison' / 'comparison.json'}" in done.stderr


def test_a_runs_evaluations_ship_as_the_record_the_hold_row_reads(tmp_path, benchmark_script):
    """``ship_record.py --evaluations``: the config and one row per in-training evaluation (its
    figures, mean survival from the episode lengths, the rollback), nothing else; the destination
    must be new."""
    import pytest

    from atsd3_jax import load_config
    from atsd3_jax.training.run_dir import RunDir

    ship_record = benchmark_script("ship_record")
    run = RunDir.create(tmp_path / "run", load_config(Path(SCRIPT).parents[1] / "configs" / "paper_mode_hold.yaml"))
    for chunk in range(1, 7):
        row = {"chunk": chunk, "env_steps": 1600 * chunk, "wall_s": 60.0 * chunk, "updates": 50.0 * chunk,
               "episode_return_mean": 1.0, "learner/critic_loss": 0.1}  # fmt: skip
        if chunk % 2 == 0:
            row.update({"eval/episode_length": 250.0 * chunk, "eval/walked": 0.5, "eval/walked_per_seed": [0.5],
                        "eval/episode_return_per_seed": [3.0], "eval/q_first": 1.0,
                        "rollback_seeds": int(chunk == 4)})  # fmt: skip
        run.append_metrics(row)
    dest = tmp_path / "record"
    assert ship_record.ship_evaluations(run.path, dest) == 3
    assert sorted(p.name for p in dest.iterdir()) == ["config.yaml", "evaluations.json.gz"]
    data = json.loads(gzip.decompress((dest / "evaluations.json.gz").read_bytes()))
    assert data["ctrl_dt"] == 0.01 and data["time_budget_s"] == 10800.0
    rows = data["evaluations"]
    assert [row["survival_s_mean"] for row in rows] == pytest.approx([5.0, 10.0, 15.0])
    assert [row["rollback_seeds"] for row in rows] == [0, 1, 0]
    assert [row["env_steps"] for row in rows] == [3200, 6400, 9600]
    assert set(rows[0]) == {"env_steps", "wall_s", "rollback_seeds", "eval/walked", "survival_s_mean"}
    with pytest.raises(SystemExit, match="exists"):
        ship_record.ship_evaluations(run.path, dest)


def test_records_are_written_compact_with_every_float32_exact(tmp_path):
    """``write_json``, which the benchmarks and ``pack`` write records with: no indentation, floats at 9
    significant digits (a float32 round-trips), tuples as lists, other values as they are."""
    import numpy as np

    from atsd3_jax.analysis.records import write_json

    value = float(np.float32(0.1))  # 0.10000000149011612 as a Python float
    path = tmp_path / "record.json"
    write_json(path, {"speed": value, "rows": [(1, 2.5), {"x": 1 / 3}], "name": "a b", "ok": True})
    text = path.read_text()
    assert text == '{"speed":0.100000001,"rows":[[1,2.5],{"x":0.333333333}],"name":"a b","ok":true}\n'
    assert np.float32(json.loads(text)["speed"]) == np.float32(0.1)

"""The learned policies shipped in ``benchmarks/results`` evaluated afresh against their issues'
targets (16 episodes x 10 s, seed 0, as ``atsd3 evaluate`` runs them). Missed targets are strict
xfails whose reasons give the measured figures; a policy that reaches its target turns the xfail
into a failure, and the test's mark is then removed. Left out of the default suite (a 16 x 10 s
rollout and its compile each; with these the suite ran 2079 s in CI): ``pytest -m extended
tests/test_targets.py``."""

import json
import shutil
from pathlib import Path

import pytest
import yaml

from atsd3_jax.analysis.opensim import opensim_available
from envs.gait_reward import JOINTS as GAIT_JOINTS

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
pytestmark = pytest.mark.extended


def _evaluate_shipped(record: str, reference: str | None, tmp_path: Path) -> tuple[dict, dict | None]:
    """``evaluate_run`` on a copy of a committed run record (it writes ``eval/`` into the run), and
    the committed gait table of the reference it is measured against (None without one)."""
    from atsd3_jax.analysis.evaluation import evaluate_run

    run = tmp_path / Path(record).name
    shutil.copytree(RESULTS / record, run)
    result = evaluate_run(run, episodes=16, seconds=10.0, log=lambda *_: None)
    if reference is None:
        return result, None
    return result, json.loads((RESULTS / reference / "gait_metrics.json").read_text())


def _rmse_sd(result: dict, joint: str) -> float:
    return result["metrics"]["both"][joint]["rmse_sd"]


def _walked(result: dict) -> float:
    basics = result["basics"]
    return (basics["episodes"] - basics["falls"]) / basics["episodes"]


def _assert_walks_15_of_16_at_1_2_to_1_5_m_s(basics: dict) -> None:
    """The 3-D issues' walking target (31, 33): >= 15 of 16 episodes walk 10 s, at 1.2-1.5 m/s."""
    assert basics["episodes"] - basics["falls"] >= 15, basics
    assert 1.2 <= basics["walking_speed_mps"] <= 1.5, basics


def _assert_the_hip_metabolic_target(result: dict, alone: dict) -> None:
    """Issue 15's hip target: >= 90 % walk, the metabolic proxy >= 15 % below the reference's at its
    speed +/-0.1 m/s, and no joint's RMSE worse than the reference's."""
    assisted, unassisted = result["basics"], alone["basics"]
    assert _walked(result) >= 0.9, assisted
    assert abs(assisted["walking_speed_mps"] - unassisted["walking_speed_mps"]) <= 0.1, assisted
    ratios = {j: _rmse_sd(result, j) / _rmse_sd(alone, j) for j in GAIT_JOINTS}
    assert all(x <= 1.0 for x in ratios.values()), ratios
    assert assisted["metabolic_proxy"] <= 0.85 * unassisted["metabolic_proxy"], (assisted, unassisted)


@pytest.mark.xfail(strict=True, reason=(
    "issue 14, measured (the residual on the reflex parameters, the 2 h budget): 14 of 16 walk 10 s at 1.40 m/s, "
    "RMSE / the reflex walker's 0.79 / 0.83 / 0.98 on hip flexion, knee, ankle (hip adduction locked on the "
    "planar leg: 1.00); target: >= 90 % walk, speed within 0.2 m/s, RMSE <= 0.5x on all four"))  # fmt: skip
def test_gait_adjustment_on_the_reflex_parameters_halves_the_walkers_rmse(tmp_path):
    """Issue 14's gait-adjustment target for AT_SD3 over the planar reflex walker (params_2D_pace),
    modulating its reflex parameters (``gait_adjust_modulation``, the best record; the residual on the
    excitations, ``gait_adjust/v3``, is a history record without its policy since 2026-12-24)."""
    _assert_the_gait_adjustment_target(*_evaluate_shipped("gait_adjust/modulation", "reflex/planar_pace", tmp_path))


def _assert_the_gait_adjustment_target(result: dict, alone: dict) -> None:
    """Issue 14's gait-adjustment target: >= 90 % walk 10 s, speed within 0.2 m/s of the target,
    and every joint's RMSE at most half the reflex walker's alone."""
    basics = result["basics"]
    assert _walked(result) >= 0.9, basics
    assert abs(basics["walking_speed_mps"] - basics["target_speed_mps"]) <= 0.2, basics
    ratios = {j: _rmse_sd(result, j) / _rmse_sd(alone, j) for j in GAIT_JOINTS}
    assert all(x <= 0.5 for x in ratios.values()), ratios


def test_paper_mode_at_sd3_walks_5_s_in_excitations(tmp_path):
    """Issue 14's paper-mode target: AT_SD3 acting in the excitations directly, no reflex under it
    (met at one checkpoint by at_sd3_dagger and by at_sd3_dagger_freeze, the better: the reflex
    walker's prior data, DAgger's labels for the cloning term, statistics frozen at the warm-up's end)."""
    result, _ = _evaluate_shipped("paper_mode/at_sd3_dagger_freeze", None, tmp_path)
    assert result["run"]["variant"] == "AT_SD3"  # not "AT_SD3+reflex": no reflex controller under it
    basics = result["basics"]
    assert basics["survival_s_mean"] >= 5.0 and basics["forward_speed_mps"] >= 0.5, basics


def test_the_3d_walker_walks_15_of_16_episodes_at_1_2_to_1_5_m_s(tmp_path):
    """Issue 31's 3-D target: the shipped walker (``benchmarks/results/walk3d``: the 3-D model,
    init_qpos_noise >= 0.02) walks 10 s in >= 15 of 16 episodes at 1.2-1.5 m/s (met 2026-12-24 by
    stage 3's generation-39 mean, ``reflex/r3d_yaw7``: 15 of 16 at 1.33 m/s; the stage-2 walker
    before it, ``reflex/walk3d_stage2``, 14 of 16)."""
    result, _ = _evaluate_shipped("walk3d", None, tmp_path)
    basics = result["basics"]
    env = yaml.safe_load((RESULTS / "walk3d" / "config.yaml").read_text())["env"]
    assert env["model"] == "3d" and env["init_qpos_noise"] >= 0.02, env
    _assert_walks_15_of_16_at_1_2_to_1_5_m_s(basics)


def test_the_3d_walker_found_within_3_h_walks_15_of_16_episodes(tmp_path):
    """Issue 31's time target: the walker of the second route (``reflex/walk3d_route``, stage 3b's
    generation-45 mean), found 147.2 min into CMA-ES from ``params_3D_cmaes`` by the route's
    clocks (``reflex/r3d_wheels_yaw/route.json``), walks >= 15 of 16 at 1.2-1.5 m/s."""
    clock = json.loads((RESULTS / "reflex/r3d_wheels_yaw/route.json").read_text())["clock_min"]
    assert clock["to_15_of_16"] <= 180.0, clock
    result, _ = _evaluate_shipped("reflex/walk3d_route", None, tmp_path)
    _assert_walks_15_of_16_at_1_2_to_1_5_m_s(result["basics"])


def _opensim_walker(record: str, measured: str) -> pytest.param:
    return pytest.param(
        record,
        marks=pytest.mark.xfail(
            strict=True,
            reason=(f"issue 31, measured (atsd3 opensim {record} --episodes 8): {measured}; target: >= 7 of 8"),
        ),
        id=record,
    )


@pytest.mark.skipif(not opensim_available(), reason="no OpenSim venv here (make opensim)")
@pytest.mark.parametrize("record", [
    _opensim_walker("reflex/planar_pace", "5 of 8 walk 10 s in OpenSim (8 of 8 here), 2026-12-22"),
    _opensim_walker("walk3d", "3 of 8 (7 of 8 here; the stage-2 walker before it 5 of 8), 2026-12-24"),
    _opensim_walker("paper_mode/at_sd3_dagger_freeze", "3 of 8 (7 of 8 here), 2026-12-22"),
])  # fmt: skip
def test_every_shipped_walker_walks_7_of_8_perturbed_episodes_in_opensim(record, tmp_path):
    """Issue 31's OpenSim target: each shipped walker (planar, 3-D, learned), its whole controller run
    in OpenSim 4.6's L2M2019Env from 8 perturbed starts (the run's env.init_qpos_noise), walks 10 s in
    >= 7 of them. About 10 min a walker; skipped where the OpenSim venv is not."""
    from atsd3_jax.analysis.opensim import compare_run

    run = tmp_path / Path(record).name
    shutil.copytree(RESULTS / record, run)
    summary = compare_run(run, seconds=10.0, episodes=8, log=lambda *_: None)
    assert summary["walked_opensim"] >= 7, [row["opensim"] for row in summary["episodes_rows"]]


@pytest.mark.xfail(strict=True, reason=(
    "issue 33, measured (configs/gait_adjust_3d.yaml, its 3 h, the last checkpoint, 2026-12-24): 14 of 16 walk 10 s "
    "at 1.24 m/s, RMSE / the 3-D walker's 0.98 / 0.99 / 0.99 / 0.99 on hip ad/abduction, hip flexion, knee, ankle; "
    "target: >= 15 of 16 at 1.2-1.5 m/s, RMSE <= 0.5x on all four"))  # fmt: skip
def test_the_3d_gait_adjustment_halves_the_3d_walkers_rmse(tmp_path):
    """Issue 33's target: AT_SD3 over the 3-D walker (``benchmarks/results/adjust3d``, 3 h) walks 10 s
    in >= 15 of 16 episodes at 1.2-1.5 m/s, every joint's RMSE at most half its base walker's
    (``reflex/walk3d_stage2``, the shipped 3-D walker when it ran)."""
    result, alone = _evaluate_shipped("adjust3d", "reflex/walk3d_stage2", tmp_path)
    _assert_walks_15_of_16_at_1_2_to_1_5_m_s(result["basics"])
    ratios = {j: _rmse_sd(result, j) / _rmse_sd(alone, j) for j in GAIT_JOINTS}
    assert all(x <= 0.5 for x in ratios.values()), ratios


@pytest.mark.xfail(strict=True, reason=(
    "issue 15, measured (the record, checkpoint 229 at 59 min of the 2 h): 14 of 16 walk 10 s, ankle RMSE 1.68 SD "
    "= 1.16x the unassisted patient's 1.45 (at the budget's end: 12 of 16, 1.69 SD); target: >= 90 % walk, ankle "
    "RMSE <= 0.5x unassisted"))  # fmt: skip
def test_learned_ankle_assistance_carries_the_weak_plantarflexor_patient(tmp_path):
    """Issue 15's target for AT_SD3-learned ankle assistance of the ``weak_plantarflexors`` patient."""
    result, alone = _evaluate_shipped("patients/exo_weak_plantarflexors", "patients/unassisted_weak_plantarflexors",
                                      tmp_path)  # fmt: skip
    assert _walked(result) >= 0.9, result["basics"]
    ankle, unassisted = _rmse_sd(result, "ankle_dorsiflexion"), _rmse_sd(alone, "ankle_dorsiflexion")
    assert ankle <= 0.5 * unassisted, (ankle, unassisted)


@pytest.mark.xfail(strict=True, reason=(
    "issue 15, measured (68 min of the 2 h): metabolic proxy 0.0777 per step against 0.0776 without the device "
    "(+0.1 %), speed -0.05 m/s, RMSE 0.94-1.00x, 1 of 16 falls; target: >= 15 % lower at +/-0.1 m/s, RMSE "
    "no worse"))  # fmt: skip
def test_learned_hip_assistance_cuts_the_metabolic_proxy_by_15_percent(tmp_path):
    """Issue 15's target for AT_SD3-learned bilateral hip assistance of the healthy leg, against the
    reflex walker without the device (the walkers that fall are counted against it too)."""
    _assert_the_hip_metabolic_target(*_evaluate_shipped("patients/exo_hip_healthy", "patients/unassisted_healthy",
                                                         tmp_path))  # fmt: skip


@pytest.mark.xfail(strict=True, reason=(
    "issue 15, measured (65 min of the 2 h): step-length symmetry index 17.3 % against the unassisted "
    "patient's 1.5 %, 3 of 16 fall (unassisted 6); target: <= 0.74 %, no more falls"))  # fmt: skip
def test_learned_assistance_halves_the_hemiparetic_step_asymmetry(tmp_path):
    """Issue 15's target for AT_SD3-learned right-leg assistance of the ``hemiparetic_right`` patient,
    against the patient's own per-leg reflex walker without the device (params_2D_hemiparetic_right):
    the step-length symmetry index at least 50 % lower, with no more falls."""
    result, alone = _evaluate_shipped("patients/exo_hemiparetic_right", "reflex/hemiparetic_right", tmp_path)
    assisted, unassisted = result["basics"], alone["basics"]
    assert assisted["falls"] <= unassisted["falls"], (assisted, unassisted)
    si, si_alone = assisted["step_length_symmetry_index"], unassisted["step_length_symmetry_index"]
    assert si <= 0.5 * si_alone, (si, si_alone)


@pytest.mark.xfail(strict=True, reason=(
    "issue 15, measured (60 CMA-ES generations per arm, 79-80 min each, shared): the wearer adapted to 0.3 x "
    "proportional hip assistance with the device's 8.5 kg spends 0.0468 per step against 0.0439 for the "
    "same search without the device (+6.5 %), hip flexion RMSE 1.01x, 1 of 16 falls; target: >= 15 % lower "
    "at +/-0.1 m/s, RMSE no worse"))  # fmt: skip
def test_the_wearer_adapted_to_hip_assistance_spends_15_percent_less_than_adapted_without_it(tmp_path):
    """Issue 15's hip target with the wearer's adaptation (CMA-ES over the reflex walker with the
    metabolic proxy in the fitness, ``configs/exo_hip_coadapt.yaml``), against the same search
    without the device: the saving the device itself gives, not the re-tuning's."""
    _assert_the_hip_metabolic_target(*_evaluate_shipped("patients/exo_hip_coadapt",
                                                         "patients/exo_hip_coadapt_unassisted", tmp_path))  # fmt: skip

"""``atsd3 opensim``: a run's whole controller in OpenSim's L2M2019Env (its own venv, ``make opensim``)
beside the same episode in the project's env. The OpenSim test runs where that venv is, and is
skipped where it is not (CI)."""

import json
import shutil
from pathlib import Path

import pytest

from atsd3_jax import cli
from atsd3_jax.analysis import opensim
from atsd3_jax.errors import EvaluationError

ROOT = Path(__file__).resolve().parents[1]
PLANAR_WALKER = ROOT / "benchmarks" / "results" / "reflex" / "planar_pace"  # params_2D_pace, env.init_qpos_noise 0.02


def test_without_the_opensim_venv_the_error_names_the_fix(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("ATSD3_OPENSIM_PYTHON", str(tmp_path / "nowhere" / "python"))
    with pytest.raises(EvaluationError, match="make opensim"):
        opensim.OpenSimEnv("2d", ())
    assert not opensim.opensim_available()
    run = tmp_path / "walker"
    shutil.copytree(PLANAR_WALKER, run)
    assert cli.main(["opensim", str(run), "--seconds", "0.1"]) == 2
    assert "make opensim" in capsys.readouterr().err
    assert not (run / "eval").exists()  # nothing written before the check


def test_a_worker_that_dies_is_reported_with_its_output(tmp_path):
    python = tmp_path / "python"
    python.write_text("#!/bin/sh\necho 'no OpenSim in here' >&2\nexit 3\n")
    python.chmod(0o755)
    with pytest.raises(EvaluationError, match=r"(?s)exit 3.*no OpenSim in here"):
        opensim.OpenSimEnv("3d", (), python=python)


@pytest.mark.slow
@pytest.mark.skipif(not opensim.opensim_available(), reason="no OpenSim venv here (make opensim)")
def test_the_planar_walker_takes_the_same_first_steps_in_opensim(tmp_path):
    """The shipped planar walker from the same perturbed start in both sims for 0.5 s: both up, the
    same distance within 2 cm, the joint angles within 3 degrees RMS (measured 2026-12-22: 0.68 and
    0.67 m, 2.66 degrees; over 1 s the sims part, 1.43 and 1.36 m, 4.0 degrees)."""
    run = tmp_path / "walker"
    shutil.copytree(PLANAR_WALKER, run)
    summary = opensim.compare_run(run, seconds=0.5, episodes=1, log=lambda *_: None)
    row = summary["episodes_rows"][0]
    assert row["opensim"]["walked"] and row["here"]["walked"] and row["common_s"] == pytest.approx(0.5)
    assert abs(row["opensim"]["distance_m"] - row["here"]["distance_m"]) < 0.02, row
    assert row["joint_rmse_deg"] < 3.0, row
    assert json.loads((run / "eval" / "opensim.json").read_text())["walked_opensim"] == 1


@pytest.mark.slow
@pytest.mark.skipif(not opensim.opensim_available(), reason="no OpenSim venv here (make opensim)")
def test_the_worker_reports_its_state_and_restarts_from_it():
    """The probe, set_state, moment-arm and dynamics messages (benchmarks/sim_step_agreement.py): a
    worker put in a probed state and given the same excitations retraces the episode (measured
    2026-12-24: 0.001-0.005 degrees over 10 steps from 24 walking states); the probe's tendon force
    is the tendon's at its length; the mass matrix is symmetric and positive definite."""
    import numpy as np

    action = np.full(22, 0.05)
    action[[6, 17]] = 0.6  # the vasti
    with opensim.OpenSimEnv("3d", ()) as sim:
        first = sim.reset({"knee_angle_r": -0.3}, {"knee_angle_r": -1.0}, probe=True)["probe"]
        probes = [sim.step(action, probe=True)["probe"] for _ in range(4)]
        assert probes[-1]["time"] == pytest.approx(0.04)
        assert set(first["q"]) >= {"knee_angle_r", "pelvis_ty"} and len(first["tendon_force"]) == 22
        assert sum(first["feet"]["foot_r"]["ground"][:3]) < 0  # the ground is pushed down
        sim.set_state(probes[0]["y"], probes[0]["time"])
        again = [sim.step(action, probe=True)["probe"] for _ in range(3)]
        for a, b in zip(again, probes[1:], strict=True):
            assert max(abs(a["q"][c] - b["q"][c]) for c in a["q"]) < 1e-5
        arms = sim.moment_arms(["knee_angle_r", "hip_flexion_r"])
        assert arms["vasti_r"]["knee_angle_r"] > 0.02 and abs(arms["vasti_r"]["hip_flexion_r"]) < 1e-9
        dyn = sim.dynamics()
        mass = np.asarray(dyn["mass_matrix"])
        np.testing.assert_allclose(mass, mass.T, atol=1e-9)
        assert np.linalg.eigvalsh(mass).min() > 0 and mass[dyn["u_index"]["pelvis_ty"]].max() == pytest.approx(75.1646)

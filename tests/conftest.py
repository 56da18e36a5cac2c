"""Test set-up: JAX on CPU, the persistent compilation cache on, shared compiled fixtures.

The suite runs on both cores through pytest-xdist (``-n 2 --dist loadgroup`` in pyproject.toml):
each file is one group that runs whole on one worker, so its module fixtures compile once; the
files that share the minutes-long ``smoke_leg_run`` are one group (no worker waits for the other's
smoke run), and the groups go out longest first (``GROUP_ORDER``, from a cold run's durations), so
neither worker is left with a long file at the end. ``shared_once`` makes a session fixture once
for all workers, under a file lock in the run's common temporary directory.
"""

import contextlib
import fcntl
import json
import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")

import pytest

from atsd3_jax.training.runtime import enable_compilation_cache

enable_compilation_cache()


def _load_benchmark(name: str):
    """benchmarks/<name>.py loaded as a module (benchmarks/ on sys.path, as when it runs)."""
    import importlib.util
    import sys
    from pathlib import Path

    benchmarks = str(Path(__file__).resolve().parents[1] / "benchmarks")
    if benchmarks not in sys.path:  # a script may import another, as when run
        sys.path.append(benchmarks)
    spec = importlib.util.spec_from_file_location(name, f"{benchmarks}/{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def benchmark_script():
    """Loads a benchmarks/ script as a module: ``benchmark_script("ship_record")``."""
    return _load_benchmark


@pytest.fixture(scope="session")
def mj_model():
    from envs import load_mj_model

    return load_mj_model()


@pytest.fixture(scope="session")
def physics(mj_model):
    from envs.physics import LegPhysics

    return LegPhysics(mj_model)


@pytest.fixture(scope="session")
def rollouts():
    from envs.model.fidelity import load_rollouts

    return load_rollouts()


@pytest.fixture(scope="session")
def native_replays(mj_model, rollouts):
    from envs.model.fidelity import replay_all_native

    return replay_all_native(mj_model, rollouts)


@pytest.fixture(scope="session")
def mjx_replays(physics, rollouts):
    """The 3 OpenSim patterns replayed through MJX at once (one compile), float32."""
    import numpy as np

    from envs.model.fidelity import REPLAY_SECONDS, replay_mjx

    n = round(REPLAY_SECONDS / 0.01)
    actions = np.stack([np.asarray(r["actions"])[:n] for r in rollouts["rollouts"]])
    qpos, compiled = replay_mjx(physics, actions)
    return {r["pattern"]: qpos[i] for i, r in enumerate(rollouts["rollouts"])}, compiled


SMOKE_LEG_FILES = ("test_runs.py", "test_evaluation.py", "test_notebooks.py")  # the users of smoke_leg_run
# groups by cold-run cost, longest first (2026-12-21, empty compilation cache); the rest follow in file order
GROUP_ORDER = ("smoke_leg", "test_patients.py", "test_residual.py", "test_es.py", "test_train.py", "test_at_sd3.py",
               "test_env.py", "test_fidelity.py", "test_param_noise.py")  # fmt: skip


def _group(item) -> str:
    name = item.path.name
    return "smoke_leg" if name in SMOKE_LEG_FILES else name


@pytest.hookimpl(tryfirst=True)  # before xdist's own hook, which reads the groups into the node ids
def pytest_collection_modifyitems(config, items):
    """Each test in its xdist group (its file, or the smoke-leg files together), groups longest first."""
    rank = {name: k for k, name in enumerate(GROUP_ORDER)}
    first_seen: dict[str, int] = {}
    for item in items:
        first_seen.setdefault(_group(item), len(first_seen))
        item.add_marker(pytest.mark.xdist_group(_group(item)))
    items.sort(key=lambda item: (rank.get(_group(item), len(rank)), first_seen[_group(item)]))


@contextlib.contextmanager
def shared_once(tmp_path_factory, name: str):
    """``(directory, done)`` under an exclusive lock: the same directory for every xdist worker of
    this run (the workers' common temporary root), ``done`` True when a worker already made it.
    Without xdist it is the session's own temporary directory."""
    base = tmp_path_factory.getbasetemp()
    root = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base
    directory = root / f"shared_{name}"
    with open(root / f"shared_{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield directory, (directory / "done.json").is_file()
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


@pytest.fixture(scope="session")
def smoke_leg_run(tmp_path_factory):
    """``atsd3 train --config configs/smoke.yaml`` in a fresh process (tiny AT_SD3 on the leg), run once
    per test run (shared by the xdist workers): (run directory, the process's output). Tests that
    write into it use a copy."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    with shared_once(tmp_path_factory, "smoke_leg") as (directory, done):
        path = directory / "smoke"
        if not done:
            directory.mkdir(exist_ok=True)
            run = subprocess.run(
                [sys.executable, "-m", "atsd3_jax.cli", "train", "--config", "configs/smoke.yaml", "--run-dir",
                 str(path)],
                cwd=root,
                env={**os.environ, "PYTHONUNBUFFERED": "1"},
                capture_output=True,
                text=True,
                timeout=900,
            )  # fmt: skip
            output = run.stdout + run.stderr
            assert run.returncode == 0, output
            (directory / "done.json").write_text(json.dumps({"output": output}))
        output = json.loads((directory / "done.json").read_text())["output"]
    return path, output

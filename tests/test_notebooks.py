"""The notebooks run top to bottom (nbmake) at CI size, and the committed copies carry no outputs."""

import shutil
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


def test_the_notebooks_are_there_without_outputs():
    assert [p.name for p in NOTEBOOKS] == ["01_quickstart.ipynb", "02_gait_analysis.ipynb"]
    for path in NOTEBOOKS:
        cells = nbformat.read(path, as_version=4).cells
        assert all(not c.get("outputs") and c.get("execution_count") is None for c in cells if c.cell_type == "code")


@pytest.mark.notebook
@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs_top_to_bottom(path, smoke_leg_run, tmp_path, monkeypatch):
    from nbmake.nb_run import NotebookRun

    monkeypatch.setenv("ATSD3_NOTEBOOK_SMALL", "1")
    monkeypatch.setenv("ATSD3_ROOT", str(ROOT))
    run = tmp_path / "smoke"
    shutil.copytree(smoke_leg_run[0], run)  # 02 evaluates it instead of training its own
    monkeypatch.setenv("ATSD3_NOTEBOOK_RUNS", str(run))
    result = NotebookRun(path, default_timeout=900).execute()
    assert result.error is None, result.error.summary + "\n" + result.error.trace[-3000:]

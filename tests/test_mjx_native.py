"""MJX and native MuJoCo run the same physics: float64 agreement, in a fresh x64 process."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).with_name("mjx_native_x64.py")


@pytest.mark.slow
@pytest.mark.parametrize("pattern", ["random", "sine"])
def test_mjx_matches_native_in_float64(pattern):
    env = dict(os.environ, JAX_ENABLE_X64="1", JAX_PLATFORMS="cpu")
    env["PYTHONPATH"] = str(SCRIPT.parents[1]) + os.pathsep + env.get("PYTHONPATH", "")
    out = subprocess.run(
        [sys.executable, str(SCRIPT), "30", pattern], capture_output=True, text=True, env=env, timeout=900
    )
    assert out.returncode == 0, out.stderr[-3000:]
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["dtype"] == "float64"
    assert max(result["max_abs_qpos_diff_per_step"]) < 1e-9  # 300 physics steps, contacts active

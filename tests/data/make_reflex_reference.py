"""Make ``tests/data/reflex_reference.npz``: osim-rl 3.0.11's own reflex controller on this env.

osim-rl's NumPy controller files (``osim/control/osim_loco_reflex_song2019.py`` over
``envs/control/loco_reflex_song2019.py``, from the 3.0.11 sdist, run unmodified) drive the MJX
leg in closed loop; every step's observation and the controller's 22 excitations are recorded.
``tests/test_reflex.py`` feeds the same observations to ``atsd3_jax.agents.reflex`` and compares.

osim-rl's wheel installs a top-level package ``envs`` that would shadow this project's, so nothing
is installed: the two files are loaded by path, and the controller's one import
(``from envs.control.loco_reflex_song2019 import LocoCtrl``) is served from ``sys.modules`` while
it loads.

    python tests/data/make_reflex_reference.py                # downloads the sdist with pip
    python tests/data/make_reflex_reference.py --osim-rl DIR  # an extracted osim-rl-3.0.11 sdist

Sequences: planar model + params_2D (10 s), 3-D + params_3D_init (until it falls), 3-D with
perturbed parameters (quirks as shipped, and with both quirks fixed: the hip-abduction angle fed
where osim-rl reads the rate, and BFSH_8_PG set from its own parameter).
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
OUT = Path(__file__).resolve().parent / "reflex_reference.npz"
OSIM_RL_VERSION = "3.0.11"
LABELS = ("HAB", "HAD", "HFL", "GLU", "HAM", "RF", "VAS", "BFSH", "GAS", "SOL", "TA")


def fetch_sdist(workdir: Path) -> Path:
    """pip download the osim-rl sdist (no install) and extract it; the extracted root."""
    subprocess.run(
        [sys.executable, "-m", "pip", "download", "--no-deps", "--no-binary", ":all:",
         f"osim-rl=={OSIM_RL_VERSION}", "-d", str(workdir)],
        check=True,
    )  # fmt: skip
    archive = next(workdir.glob(f"osim-rl-{OSIM_RL_VERSION}.tar.gz"))
    with tarfile.open(archive) as tar:
        tar.extractall(workdir, filter="data")
    return workdir / f"osim-rl-{OSIM_RL_VERSION}"


def load_osim_reflex(sdist: Path):
    """osim-rl's ``OsimReflexCtrl`` class, loaded by path without touching this project's ``envs``."""

    def load(name: str, path: Path):
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module

    loco = load("osim_rl_loco_reflex_song2019", sdist / "envs/control/loco_reflex_song2019.py")
    key = "envs.control.loco_reflex_song2019"
    saved = sys.modules.get(key)
    sys.modules[key] = loco
    try:
        osim = load("osim_rl_osim_loco_reflex_song2019", sdist / "osim/control/osim_loco_reflex_song2019.py")
    finally:
        if saved is None:
            del sys.modules[key]
        else:
            sys.modules[key] = saved
    return osim.OsimReflexCtrl


def obs_dict(obs: np.ndarray, abduction_angle_as_rate: bool = False) -> dict:
    """L2M2019Env.get_observation_dict from the 339-d observation (its get_observation, inverted).

    ``abduction_angle_as_rate``: put the hip-abduction angle in the rate slot, the only place the
    controller reads it (its alpha_f quirk), which makes osim-rl's code compute the fixed alpha_f.
    """
    obs = np.asarray(obs, np.float64)
    p = obs[242:251]
    out = {"v_tgt_field": obs[:242].reshape(2, 11, 11),
           "pelvis": {"height": p[0], "pitch": p[1], "roll": p[2], "vel": list(p[3:9])}}  # fmt: skip
    for k, leg in enumerate(("r_leg", "l_leg")):
        v = obs[251 + 44 * k : 251 + 44 * (k + 1)]
        joints = ("hip_abd", "hip", "knee", "ankle")
        d = {"ground_reaction_forces": list(v[0:3]),
             "joint": dict(zip(joints, v[3:7], strict=True)),
             "d_joint": dict(zip(joints, v[7:11], strict=True))}  # fmt: skip
        if abduction_angle_as_rate:
            d["d_joint"]["hip_abd"] = d["joint"]["hip_abd"]
        for m, label in enumerate(LABELS):
            d[label] = dict(zip("flv", v[11 + 3 * m : 14 + 3 * m], strict=True))
        out[leg] = d
    return out


def record(osim_ctrl_cls, model: str, params: np.ndarray, steps: int, fixed: bool = False) -> dict:
    """Closed loop: osim-rl's controller drives the env from the osim-rl example pose, difficulty 0."""
    import jax

    import envs
    from atsd3_jax.agents.reflex import PARAMS_INDEX
    from atsd3_jax.config import OSIM_RL_INIT_POSE

    env = envs.load("l2m2019", {"difficulty": 0, "model": model, "init_pose": OSIM_RL_INIT_POSE})
    reset, step = jax.jit(env.reset), jax.jit(env.step)
    state = reset(jax.random.PRNGKey(0))
    mode = sys.intern("2D" if model == "planar" else "3D")  # osim-rl tests `mode is '2D'`
    ctrl = osim_ctrl_cls(mode=mode)
    ctrl.reset()
    ctrl.set_control_params(np.asarray(params, np.float64))
    if fixed:
        for leg in ("r_leg", "l_leg"):
            ctrl.ctrl.cp[leg]["BFSH_8_PG"] = float(params[PARAMS_INDEX["BFSH_8_PG"]]) * 1.0
    observations, excitations = [], []
    for _ in range(steps):
        obs = np.asarray(state.obs)
        action = np.asarray(ctrl.update(obs_dict(obs, abduction_angle_as_rate=fixed)), np.float64)
        observations.append(obs)
        excitations.append(action)
        state = step(state, jax.numpy.asarray(action, jax.numpy.float32))
        if float(state.done):
            break
    x = float(state.data.qpos[0])
    print(f"{model:6s} fixed={fixed!s:5s} {len(observations):4d} steps, pelvis x {x:.2f} m, "
          f"height {float(state.obs[242]):.2f} m, done={bool(state.done)}")  # fmt: skip
    return {"obs": np.array(observations, np.float32), "excitations": np.array(excitations), "distance": x}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--osim-rl", type=Path, help="an extracted osim-rl 3.0.11 sdist (default: pip download)")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    from atsd3_jax.agents.reflex import load_params

    with tempfile.TemporaryDirectory() as tmp:
        sdist = args.osim_rl or fetch_sdist(Path(tmp))
        ctrl_cls = load_osim_reflex(sdist)
        p2d, p3d = load_params("params_2D"), load_params("params_3D_init")
        perturbed = p3d * (1.0 + 0.15 * np.random.default_rng(0).standard_normal(p3d.shape))
        sequences = {
            "planar_params_2D": ("2d", False, p2d, record(ctrl_cls, "planar", p2d, 1000)),
            "3d_params_3D_init": ("3d", False, p3d, record(ctrl_cls, "3d", p3d, 300)),
            "3d_perturbed": ("3d", False, perturbed, record(ctrl_cls, "3d", perturbed, 300)),
            "3d_perturbed_fixed": ("3d", True, perturbed, record(ctrl_cls, "3d", perturbed, 300, fixed=True)),
        }
    arrays = {"names": np.array(list(sequences))}
    for name, (mode, fixed, params, rec) in sequences.items():
        arrays[f"{name}/mode"] = np.array(mode)
        arrays[f"{name}/fix_quirks"] = np.array(fixed)
        arrays[f"{name}/params"] = params
        arrays[f"{name}/obs"] = rec["obs"]
        arrays[f"{name}/excitations"] = rec["excitations"]
        arrays[f"{name}/distance"] = np.array(rec["distance"])
    np.savez_compressed(args.out, **arrays)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

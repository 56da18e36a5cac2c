"""Fit the MuJoCo approximations of the OpenSim knee and muscle paths; writes ``path_fit.json``.

OpenSim states three things that MJCF cannot: the knee's tibia translations as splines of the
knee angle, ConditionalPathPoints (in the path only inside a coordinate range) and
MovingPathPoints (location a spline of the knee angle). This script replaces them with
- a fixed knee hinge axis whose position is fitted to the spline tibia trajectory,
- for each muscle with such points, fixed sites at fitted positions,
by least squares on musculotendon length and moment arms against ``envs.model.osim_reference``
over a grid of poses spanning the coordinate ranges used in walking. The fixed path points of
the .osim are kept exactly. Run: ``python -m envs.model.fit_paths`` then
``python -m envs.model.build_mjcf``.

``--walking-range`` fits the muscles over the walking sub-ranges of ``FIT_RANGES`` alone and writes
``path_fit_walking.json`` (the ``env.muscle_paths: walking_range`` variant of the model): there the
iliopsoas' conditional point, active below 45 deg of hip flexion, stays where the .osim has it, and
the quadriceps' and gastrocnemius' stand-ins fit the knee angles of walking rather than deep flexion.
"""

from __future__ import annotations

import copy
import json
import sys
import zlib

import mujoco
import numpy as np
from scipy.optimize import least_squares

from envs.model.build_mjcf import PATH_FIT_JSON, PATH_FIT_WALKING_JSON, build
from envs.model.osim_reference import OsimModel, rotation

DEG = np.pi / 180.0
# Coordinate ranges (deg) the fit covers, and the sub-range walking uses (weighted x3).
FIT_RANGES = {
    "hip_flexion": ((-30.0, 90.0), (-25.0, 45.0)),
    "hip_adduction": ((-25.0, 25.0), (-12.0, 12.0)),
    "knee_angle": ((-120.0, 15.0), (-75.0, 10.0)),
    "ankle_angle": ((-50.0, 30.0), (-30.0, 20.0)),
}
# Fixed .osim via points that are fitted as well because the muscle's other points moved:
# the vasti's mid-femur point P2 (its quadriceps path has only femur points before the knee).
EXTRA_FITTED_POINTS = {"vasti": (1,)}
MUSCLE_COORDS = {
    "hamstrings": ("hip_flexion", "hip_adduction", "knee_angle"),
    "iliopsoas": ("hip_flexion", "hip_adduction"),
    "rect_fem": ("hip_flexion", "hip_adduction", "knee_angle"),
    "vasti": ("knee_angle",),
    "gastroc": ("knee_angle", "ankle_angle"),
}


def fit_knee(osim: OsimModel, knee_range_deg: tuple[float, float] = (-120.0, 10.0)) -> dict:
    """Fixed knee hinge best matching the spline tibia trajectory, exact at knee angle 0.

    The tibia body sits where OpenSim puts it at 0 (the L2M2019 reset pose); the hinge anchor is
    the fitted centre of rotation over ``knee_range_deg`` (the model's: the whole range, walking's
    above -80 deg weighted x3; a narrower range is nearer the instantaneous centre there,
    ``benchmarks/sim_step_agreement.py --knee-fit``).
    """
    knee = next(j for j in osim.joints if j.name == "knee_r")
    fx, fy = knee.axes[3][3], knee.axes[4][3]
    lo, hi = knee_range_deg
    qs = np.radians(np.linspace(lo, hi, round(hi - lo) + 1))
    target = np.array([[fx(q), fy(q)] for q in qs])
    pos0 = np.array([fx(0.0), fy(0.0)])
    weight = np.where(qs > np.radians(-80), 1.0, 1.0 / 3.0)

    def origin(anchor):
        return np.array([anchor + rotation([0, 0, 1], q)[:2, :2] @ (pos0 - anchor) for q in qs])

    anchor = least_squares(lambda a: ((origin(a) - target) * weight[:, None]).ravel(), [0.0, -0.4]).x
    err = np.linalg.norm(origin(anchor) - target, axis=1)
    return {
        "tibia_pos": [round(float(v), 6) for v in pos0],
        "hinge_pos": [round(float(v), 6) for v in anchor - pos0],
        "max_error_m": round(float(err.max()), 6),
        "max_error_walking_range_m": round(float(err[qs > np.radians(-80)].max()), 6),
    }


def initial_paths(osim: OsimModel) -> dict:
    """Starting representation of the muscles with conditional or moving points.

    Every fixed .osim point stays where it is. A conditional point that is active in walking
    (hamstrings, iliopsoas, gastrocnemius) becomes a fixed site whose position is fitted. The
    quadriceps' moving insertion (the patella's path) and deep-flexion conditional point become a
    fitted femur site (the patellar groove) and a fitted tibia site (the insertion).
    """
    out = {}
    for muscle in MUSCLE_COORDS:
        path = []
        for p in osim.muscles[f"{muscle}_r"]["path_points"]:
            if p["type"] == "MovingPathPoint":
                loc = [float(osim_fn(p, a)) for a in "xyz"]
            else:
                loc = p["location"]
            el = {"body": p["body"], "pos": list(map(float, loc))}
            if p["type"] != "PathPoint" or len(path) in EXTRA_FITTED_POINTS.get(muscle, ()):
                el["fit_site"] = True
            path.append(el)
        out[muscle] = {"path": path}
    return out


def osim_fn(point: dict, axis: str) -> float:
    from envs.model.osim_reference import _function

    return _function(point[f"{axis}_location"])(0.0)


def sample_poses(coords: tuple[str, ...], n: int, seed: int, walking_only: bool = False) -> list[dict]:
    """``n`` random poses of ``coords``: every other one in the walking sub-range (all with ``walking_only``)."""
    rng = np.random.default_rng(seed)
    poses = []
    for k in range(n):
        walking = walking_only or k % 2 == 0
        pose = {}
        for c in coords:
            lo, hi = FIT_RANGES[c][1 if walking else 0]
            pose[f"{c}_r"] = float(rng.uniform(lo, hi) * DEG)
        poses.append(pose)
    return poses


class MujocoPaths:
    """MTU lengths and moment arms of the MJCF model, with path parameters editable in place."""

    def __init__(self, path_fit: dict):
        self.model = mujoco.MjModel.from_xml_string(build(path_fit=path_fit))
        self.data = mujoco.MjData(self.model)

    def evaluate(self, muscle: str, coords: dict[str, float], dof_names: list[str]):
        m, d = self.model, self.data
        d.qpos[:] = m.key("l2m2019_reset").qpos
        for name, value in coords.items():
            d.qpos[m.joint(name).qposadr[0]] = value
        mujoco.mj_fwdPosition(m, d)
        t = m.tendon(muscle).id
        length = d.ten_length[t]
        jac = tendon_jacobian(m, d)[t]
        arms = [-jac[m.joint(n).dofadr[0]] for n in dof_names]
        return float(length), np.array(arms)


def tendon_jacobian(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    """Dense [ntendon, nv] tendon Jacobian dL/dq (MuJoCo stores it sparse)."""
    dense = np.zeros((m.ntendon, m.nv))
    mujoco.mju_sparse2dense(dense, d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
    return dense


def fit_residuals(muscle: str, path_fit: dict, osim: OsimModel, walking_only: bool = False):
    """The fit's weighted residuals of a muscle's path in ``path_fit`` against OpenSim, as a function.

    The returned function maps a candidate path spec of ``muscle`` to residuals over 160 sampled
    poses: 1 unit per 1 % of MTU length and per 2 mm of moment arm, walking-range poses weighted 1,
    the others 0.5.
    """
    coords = MUSCLE_COORDS[muscle]
    poses = sample_poses(coords, 160, seed=zlib.crc32(muscle.encode()), walking_only=walking_only)
    dofs = [f"{c}_r" for c in coords]
    target_len = np.array([osim.mtu_length(f"{muscle}_r", p) for p in poses])
    target_arm = np.array([[osim.moment_arm(f"{muscle}_r", c, p) for c in dofs] for p in poses])
    walking = np.array([1.0 if walking_only or k % 2 == 0 else 0.5 for k in range(len(poses))])

    def residuals(spec: dict) -> np.ndarray:
        trial = copy.deepcopy(path_fit)
        trial["muscles"][muscle] = spec
        mj = MujocoPaths(trial)
        res = []
        for p, tl, ta, w in zip(poses, target_len, target_arm, walking, strict=True):
            length, arms = mj.evaluate(f"{muscle}_r", p, dofs)
            res.append(w * (length - tl) / tl / 0.01)  # 1 % of length ~ 1 unit
            res.extend(w * (arms - ta) / 0.002)  # 2 mm of moment arm ~ 1 unit
        return np.array(res)

    return residuals


def fit_muscle(muscle: str, path_fit: dict, osim: OsimModel, free_sites: list[int], walking_only: bool = False) -> dict:
    """Least-squares fit of the sagittal (x, y) positions of a muscle's free via sites."""
    spec = copy.deepcopy(path_fit["muscles"][muscle])
    fields = [(k, axis) for k in free_sites for axis in (0, 1)]  # sagittal (x, y) of each free site
    residuals = fit_residuals(muscle, path_fit, osim, walking_only)

    def apply(theta):
        s = copy.deepcopy(spec)
        for (k, axis), v in zip(fields, theta, strict=True):
            s["path"][k]["pos"][axis] = round(float(v), 6)
        return s

    theta0 = np.array([spec["path"][k]["pos"][axis] for k, axis in fields])
    sol = least_squares(lambda theta: residuals(apply(theta)), theta0, diff_step=1e-4, max_nfev=300)
    fitted = apply(sol.x)
    for el in fitted["path"]:
        el.pop("fit_site", None)
    return fitted


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--walking-range", action="store_true",
                        help=f"fit over the walking sub-ranges alone; write {PATH_FIT_WALKING_JSON.name}")  # fmt: skip
    args = parser.parse_args(argv)
    out = PATH_FIT_WALKING_JSON if args.walking_range else PATH_FIT_JSON
    osim = OsimModel()
    path_fit = {"knee": fit_knee(osim), "muscles": initial_paths(osim)}
    for muscle, spec in path_fit["muscles"].items():
        free = [k for k, el in enumerate(spec["path"]) if el.get("fit_site")]
        path_fit["muscles"][muscle] = fit_muscle(muscle, path_fit, osim, free, args.walking_range)
        print(muscle, json.dumps(path_fit["muscles"][muscle]), flush=True)
    out.write_text(json.dumps(path_fit, indent=1) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Exact OpenSim kinematics of gait14dof22musc, in NumPy, for building and validating the MJCF.

This module reproduces what OpenSim computes for the osim-rl L2M2019 model from the parameters in
``envs/model/data/gait14dof22musc.json``: body poses from coordinates (CustomJoint spatial
transforms with SimmSpline knee translations), muscle paths with conditional and moving path
points, musculotendon lengths and moment arms. It is the ground truth the MuJoCo approximation is
fitted to and tested against; it is not used inside the simulator.
"""

from __future__ import annotations

import functools
import itertools
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

DATA_DIR = Path(__file__).resolve().parent / "data"
REFERENCE_JSON = DATA_DIR / "gait14dof22musc.json"


@functools.cache
def load_reference(path: str | Path = REFERENCE_JSON) -> dict:
    """The parsed model description (bodies, joints, muscles, contact, limits, reference poses)."""
    with open(path) as f:
        return json.load(f)


class SimmSpline:
    """OpenSim's SimmSpline: the Forsythe-Malcolm-Moler cubic spline with linear extrapolation."""

    def __init__(self, x, y):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        n = len(x)
        b = np.zeros(n)
        c = np.zeros(n)
        d = np.zeros(n)
        if n < 2:
            raise ValueError("a spline needs at least two knots")
        if n == 2:
            b[:] = (y[1] - y[0]) / (x[1] - x[0])
        else:
            nm1 = n - 1
            d[0] = x[1] - x[0]
            c[1] = (y[1] - y[0]) / d[0]
            for i in range(1, nm1):
                d[i] = x[i + 1] - x[i]
                b[i] = 2.0 * (d[i - 1] + d[i])
                c[i + 1] = (y[i + 1] - y[i]) / d[i]
                c[i] = c[i + 1] - c[i]
            b[0] = -d[0]
            b[nm1] = -d[n - 2]
            c[0] = 0.0
            c[nm1] = 0.0
            if n > 3:
                c[0] = c[2] / (x[3] - x[1]) - c[1] / (x[2] - x[0])
                c[nm1] = c[n - 2] / (x[nm1] - x[n - 3]) - c[n - 3] / (x[n - 2] - x[n - 4])
                c[0] = c[0] * d[0] ** 2 / (x[3] - x[0])
                c[nm1] = -c[nm1] * d[n - 2] ** 2 / (x[nm1] - x[n - 4])
            for i in range(1, n):
                t = d[i - 1] / b[i - 1]
                b[i] = b[i] - t * d[i - 1]
                c[i] = c[i] - t * c[i - 1]
            c[nm1] = c[nm1] / b[nm1]
            for i in range(n - 2, -1, -1):
                c[i] = (c[i] - d[i] * c[i + 1]) / b[i]
            b[nm1] = (y[nm1] - y[n - 2]) / d[n - 2] + d[n - 2] * (c[n - 2] + 2.0 * c[nm1])
            for i in range(nm1):
                b[i] = (y[i + 1] - y[i]) / d[i] - d[i] * (c[i + 1] + 2.0 * c[i])
                d[i] = (c[i + 1] - c[i]) / d[i]
                c[i] = 3.0 * c[i]
            c[nm1] = 3.0 * c[nm1]
            d[nm1] = d[n - 2]
        self.x, self.y, self.b, self.c, self.d = x, y, b, c, d

    def __call__(self, u: float) -> float:
        x, y, b, c, d = self.x, self.y, self.b, self.c, self.d
        if u < x[0]:
            return float(y[0] + (u - x[0]) * b[0])
        if u > x[-1]:
            return float(y[-1] + (u - x[-1]) * b[-1])
        i = int(np.clip(np.searchsorted(x, u, side="right") - 1, 0, len(x) - 2))
        dx = u - x[i]
        return float(y[i] + dx * (b[i] + dx * (c[i] + dx * d[i])))


def _function(spec: dict):
    kind = spec["type"]
    if kind == "LinearFunction":
        c0, c1 = spec["coefficients"]
        return lambda q: c0 * q + c1
    if kind == "Constant":
        value = spec["value"]
        return lambda q: value
    if kind == "SimmSpline":
        return SimmSpline(spec["x"], spec["y"])
    raise ValueError(f"unsupported OpenSim function type {kind!r}")


def rotation(axis, angle: float) -> np.ndarray:
    """Rotation matrix about a (not necessarily unit) axis."""
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    x, y, z = axis
    c, s = np.cos(angle), np.sin(angle)
    C = 1.0 - c
    return np.array(
        [
            [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
            [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
            [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
        ]
    )


def _xyz_body_fixed(angles) -> np.ndarray:
    """OpenSim's orientation convention: body-fixed X-Y-Z Euler angles."""
    return rotation([1, 0, 0], angles[0]) @ rotation([0, 1, 0], angles[1]) @ rotation([0, 0, 1], angles[2])


@dataclass
class _Joint:
    name: str
    parent: str
    child: str
    parent_pos: np.ndarray
    parent_rot: np.ndarray
    axes: list  # (kind, axis, coordinate or None, function)


class OsimModel:
    """Forward kinematics and muscle paths of the OpenSim model, as OpenSim 4.6 computes them."""

    def __init__(self, reference: dict | None = None):
        self.ref = reference or load_reference()
        self.coordinates: dict[str, dict] = {}
        self.joints: list[_Joint] = []
        for j in self.ref["joints"]:
            for c in j["coordinates"]:
                self.coordinates[c["name"]] = c
            axes = []
            if j["type"] == "CustomJoint":
                for ta in j["transform_axes"]:
                    coord = ta["coordinates"][0] if ta["coordinates"] else None
                    kind = "rot" if ta["name"].startswith("rotation") else "trans"
                    axes.append((kind, np.asarray(ta["axis"], float), coord, _function(ta["function"])))
            elif j["type"] == "PinJoint":
                coord = j["coordinates"][0]["name"]
                axes.append(("rot", np.array([0.0, 0.0, 1.0]), coord, lambda q: q))
            elif j["type"] != "WeldJoint":
                raise ValueError(f"unsupported joint type {j['type']}")
            self.joints.append(
                _Joint(
                    j["name"],
                    j["parent_body"],
                    j["child_body"],
                    np.asarray(j["location_in_parent"], float),
                    _xyz_body_fixed(j["orientation_in_parent"]),
                    axes,
                )
            )
        self.muscles = {m["name"]: m for m in self.ref["muscles"]}

    def default_coordinates(self) -> dict[str, float]:
        return {name: float(c["default_value"]) for name, c in self.coordinates.items()}

    def body_poses(self, coords: dict[str, float]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Ground-frame (position, rotation) of every body for the given coordinate values."""
        q = self.default_coordinates()
        q.update(coords)
        poses = {"ground": (np.zeros(3), np.eye(3))}
        for j in self.joints:
            p_pos, p_rot = poses[j.parent]
            rot = np.eye(3)
            trans = np.zeros(3)
            for kind, axis, coord, fn in j.axes:
                value = fn(q[coord]) if coord is not None else fn(0.0)
                if kind == "rot":
                    rot = rot @ rotation(axis, value)
                else:
                    trans = trans + axis * value
            frame_pos = p_pos + p_rot @ j.parent_pos
            frame_rot = p_rot @ j.parent_rot
            poses[j.child] = (frame_pos + frame_rot @ trans, frame_rot @ rot)
        return poses

    def path_points(self, muscle: str, coords: dict[str, float]) -> list[tuple[str, np.ndarray]]:
        """Active path points of a muscle as (body, location in body frame)."""
        q = self.default_coordinates()
        q.update(coords)
        points = []
        for p in self.muscles[muscle]["path_points"]:
            if p["type"] == "ConditionalPathPoint":
                lo, hi = p["active_range"]
                if not lo <= q[p["coordinate"]] <= hi:
                    continue
                points.append((p["body"], np.asarray(p["location"], float)))
            elif p["type"] == "MovingPathPoint":
                loc = [_function(p[f"{a}_location"])(q[p[f"{a}_coordinate"]]) for a in ("x", "y", "z")]
                points.append((p["body"], np.asarray(loc, float)))
            else:
                points.append((p["body"], np.asarray(p["location"], float)))
        return points

    def mtu_length(self, muscle: str, coords: dict[str, float]) -> float:
        poses = self.body_poses(coords)
        pts = [poses[b][0] + poses[b][1] @ loc for b, loc in self.path_points(muscle, coords)]
        return float(sum(np.linalg.norm(b - a) for a, b in itertools.pairwise(pts)))

    def moment_arm(self, muscle: str, coordinate: str, coords: dict[str, float], h: float = 1e-6) -> float:
        """OpenSim moment arm -dL/dq (central difference)."""
        up = dict(coords, **{coordinate: coords.get(coordinate, self.default_coordinates()[coordinate]) + h})
        dn = dict(coords, **{coordinate: up[coordinate] - 2 * h})
        return -(self.mtu_length(muscle, up) - self.mtu_length(muscle, dn)) / (2 * h)

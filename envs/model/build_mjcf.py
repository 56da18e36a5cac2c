"""Generate the leg MJCFs ``envs/assets/gait14dof22musc.xml`` and ``..._planar.xml`` from the OpenSim data.

Inputs, both in this repository:
- ``envs/model/data/gait14dof22musc.json``: every parameter of OpenSim's
  ``gait14dof22musc_20170320.osim`` (osim-rl L2M2019 model).
- ``envs/model/data/path_fit.json``: the MuJoCo approximations of what MJCF cannot state directly
  (the knee's spline translations as a fixed hinge axis, conditional and moving path points as
  fitted sites), written by ``envs/model/fit_paths.py``; ``path_fit_walking.json`` the same fitted
  over walking's joint ranges alone (``--walking-range``), for the ``_walking`` files
  (``env.muscle_paths: walking_range``).

Conventions of the generated model:
- A static body ``ground`` carries OpenSim's ground frame (x forward, y up, z right) inside
  MuJoCo's z-up world, so every body, joint, site and inertia keeps its OpenSim numbers.
- Joints are named as the OpenSim coordinates with the same signs; hip rotation and lumbar
  extension are locked in the .osim and are welds here. qpos equals the coordinate values.
- The planar model (``gait14dof22musc_planar``, OpenSim's ``gait14dof22musc_planar_20170320.osim``,
  osim-rl's "2D") also locks pelvis_list, pelvis_rotation, pelvis_tz, hip_adduction_r and
  hip_adduction_l. OpenSim holds a locked coordinate at its default value (0 for these five), so
  their joints are omitted (welds at 0); everything else is the same as the 3-D model.
- Each muscle is a spatial tendon named as the OpenSim muscle with a force actuator of the same
  name (gain -1: ``ctrl`` is the tendon tension in N that ``envs.muscles`` computes from the
  Thelen 2003 model each physics step). Thelen parameters are the actuator ``user`` fields.
- Foot contact spheres are sites (``user`` = Hunt-Crossley parameters) and coordinate-limit
  forces are joint ``user`` fields; ``envs.physics`` applies both as forces, so the model has no
  MuJoCo contacts or constraint rows.

Run ``python -m envs.model.build_mjcf`` to regenerate the four files (3-D and planar, each with both
path fits); ``--check`` exits 1 if a committed file differs from what this script produces.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from pathlib import Path

from envs.leg_model import MODELS, MUSCLE_PATHS, PLANAR_LOCKED_COORDINATES, model_file
from envs.model.osim_reference import DATA_DIR, load_reference

# Coordinates each model variant locks (omits) in addition to the 3-D model's.
LOCKED = {"3d": (), "planar": tuple(PLANAR_LOCKED_COORDINATES)}
PATH_FIT_JSON = DATA_DIR / "path_fit.json"
PATH_FIT_WALKING_JSON = DATA_DIR / "path_fit_walking.json"  # env.muscle_paths: walking_range

PHYSICS_TIMESTEP = 0.001
MUSCLE_ORDER = (
    "abd", "add", "hamstrings", "bifemsh", "glut_max", "iliopsoas",
    "rect_fem", "vasti", "gastroc", "soleus", "tib_ant",
)  # fmt: skip
# Order of the actuator user fields (see envs.muscles.ThelenParams).
MUSCLE_USER_FIELDS = (
    "max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
    "pennation_angle_at_optimal", "max_contraction_velocity", "FmaxTendonStrain",
    "FmaxMuscleStrain", "KshapePassive", "KshapeActive", "Af", "Flen",
    "fv_linear_extrap_threshold", "maximum_pennation_angle", "activation_time_constant",
    "deactivation_time_constant", "minimum_activation", "default_activation",
    "minimum_fiber_length", "parallelogram_height",
)  # fmt: skip
CONTACT_USER_FIELDS = (
    "stiffness", "dissipation", "static_friction", "dynamic_friction", "viscous_friction",
    "transition_velocity",
)  # fmt: skip
LIMIT_USER_FIELDS = (
    "lower_limit", "upper_limit", "lower_stiffness", "upper_stiffness", "damping", "transition",
)  # fmt: skip


def fmt(x: float) -> str:
    """Deterministic short float formatting."""
    s = format(float(x), ".9g")
    return "0" if s in ("-0", "0") else s


def vec(values) -> str:
    return " ".join(fmt(v) for v in values)


def mirror(p, side: str):
    return [p[0], p[1], p[2] if side == "r" else -p[2]]


class _Xml:
    def __init__(self):
        self.lines: list[str] = []
        self.depth = 0

    def open(self, tag: str, **attrs):
        self.lines.append("  " * self.depth + f"<{tag}{self._attrs(attrs)}>")
        self.depth += 1

    def close(self, tag: str):
        self.depth -= 1
        self.lines.append("  " * self.depth + f"</{tag}>")

    def leaf(self, tag: str, **attrs):
        self.lines.append("  " * self.depth + f"<{tag}{self._attrs(attrs)}/>")

    def comment(self, text: str):
        self.lines.append("  " * self.depth + f"<!-- {text} -->")

    @staticmethod
    def _attrs(attrs) -> str:
        return "".join(f' {k.rstrip("_")}="{v}"' for k, v in attrs.items() if v is not None)


def _inertial(x: _Xml, body: dict):
    i = body["inertia_about_com"]
    x.leaf(
        "inertial",
        pos=vec(body["mass_center"]),
        mass=fmt(body["mass"]),
        diaginertia=vec([i["xx"], i["yy"], i["zz"]]),
    )


PATH_FITS = {"full_range": PATH_FIT_JSON, "walking_range": PATH_FIT_WALKING_JSON}  # leg_model.MUSCLE_PATHS


def build(reference: dict | None = None, path_fit: dict | None = None, model: str = "3d",
          muscle_paths: str = "full_range") -> str:  # fmt: skip
    """The MJCF text of one model variant ("3d" or "planar") with the ``muscle_paths`` fit's paths
    (``path_fit``, when given, instead)."""
    if model not in LOCKED:
        raise ValueError(f"unknown model {model!r}; one of {', '.join(LOCKED)}")
    locked = LOCKED[model]
    ref = reference or load_reference()
    fit_file = PATH_FITS[muscle_paths]
    if path_fit is None:
        with open(fit_file) as f:
            path_fit = json.load(f)
    bodies = {b["name"]: b for b in ref["bodies"]}
    joints = {j["name"]: j for j in ref["joints"]}
    coords = {c["name"]: c for j in ref["joints"] for c in j["coordinates"]}
    muscles = {m["name"]: m for m in ref["muscles"]}
    effective = ref["effective_muscle_parameters_opensim_4_6"]["muscles"]
    limits = {c["coordinate"]: c for c in ref["coordinate_limit_forces"]}
    spheres = {g["name"]: g for g in ref["contact_geometry"] if g["type"] == "ContactSphere"}
    hc = {}
    for force in ref["hunt_crossley_forces"]:
        params = force["contact_parameters"][0]
        for g in params["geometry"]:
            hc[g] = dict(params, transition_velocity=force["transition_velocity"])
    for name in locked:
        if coords[name]["default_value"] != 0.0:
            raise ValueError(f"locked coordinate {name!r} has default {coords[name]['default_value']}, not 0")
    knee = path_fit["knee"]
    fitted = path_fit["muscles"]
    planar_osim = f"{ref['model_name']}_planar_20170320.osim"
    planar_note = f", with {', '.join(locked)} locked at 0 as in {planar_osim}" if locked else ""

    x = _Xml()
    x.lines.append(
        "<!-- Generated by envs/model/build_mjcf.py from envs/model/data/gait14dof22musc.json "
        f"(OpenSim gait14dof22musc_20170320.osim, osim-rl L2M2019) and envs/model/data/{fit_file.name}{planar_note}. "
        "Do not edit by hand. -->"
    )
    x.open("mujoco", model=ref["model_name"] + ("_planar" if locked else ""))
    x.leaf("compiler", angle="radian", inertiafromgeom="false", autolimits="true")
    x.open("option", timestep=fmt(PHYSICS_TIMESTEP), integrator="Euler", jacobian="sparse", gravity="0 0 -9.80665")
    x.leaf("flag", eulerdamp="disable", contact="disable")
    x.close("option")
    x.open("size", nuser_jnt=str(1 + len(LIMIT_USER_FIELDS)), nuser_site=str(len(CONTACT_USER_FIELDS)))
    x.close("size")
    x.open("visual")
    x.leaf("global", offwidth="1280", offheight="720")
    x.close("visual")
    x.open("default")
    x.leaf("joint", limited="false", armature="0", damping="0")
    x.leaf("geom", contype="0", conaffinity="0", group="1", rgba="0.85 0.8 0.7 1")
    x.leaf("site", group="3", rgba="0.8 0.2 0.2 0.6")
    x.leaf("tendon", width="0.004", rgba="0.7 0.15 0.15 1")
    x.leaf("general", ctrllimited="false", forcelimited="false", gainprm="-1", biastype="none")
    x.close("default")
    x.open("asset")
    x.leaf(
        "texture", name="grid", type="2d", builtin="checker", rgb1=".3 .35 .4", rgb2=".25 .3 .35",
        width="512", height="512",
    )  # fmt: skip
    x.leaf("material", name="grid", texture="grid", texrepeat="1 1", texuniform="true")
    x.close("asset")

    x.open("worldbody")
    x.leaf("light", name="sun", pos="0 0 4", dir="0 0 -1", directional="true")
    x.leaf("geom", name="floor", type="plane", size="0 0 0.05", material="grid", rgba="1 1 1 1")
    x.comment("OpenSim ground frame: x forward, y up, z right (world: x forward, z up, y left)")
    x.open("body", name="ground", quat=vec([math.sqrt(0.5), math.sqrt(0.5), 0, 0]))

    def joint_user(coord: str) -> str:
        lim = limits.get(coord)
        if lim is None:
            return vec([0] * (1 + len(LIMIT_USER_FIELDS)))
        d2r = math.pi / 180.0
        return vec(
            [
                1,
                lim["lower_limit"] * d2r,
                lim["upper_limit"] * d2r,
                lim["lower_stiffness"] / d2r,
                lim["upper_stiffness"] / d2r,
                lim["damping"] / d2r,
                lim["transition"] * d2r,
            ]
        )

    joint_names: list[str] = []  # in qpos order

    def joint(name: str, kind: str, axis, pos=None):
        """One coordinate's joint; none for a locked coordinate (a weld at its default value 0)."""
        if name in locked:
            return
        joint_names.append(name)
        x.leaf(
            "joint", name=name, type=kind, pos=None if pos is None else vec(pos), axis=vec(axis),
            range=vec(coords[name]["range"]), user=joint_user(name),
        )  # fmt: skip

    def hinge(name: str, axis, pos=(0, 0, 0)):
        joint(name, "hinge", axis, pos)

    def sites_of(body: str):
        for m in MUSCLE_ORDER:
            for side in "rl":
                for el in _path(muscles, fitted, m, side):
                    if el["body"] == body:
                        x.leaf("site", name=el["name"], pos=vec(el["pos"]), size="0.004")

    # pelvis
    pelvis = bodies["pelvis"]
    x.open("body", name="pelvis", pos="0 0 0")
    for name, axis in (("pelvis_tx", (1, 0, 0)), ("pelvis_ty", (0, 1, 0)), ("pelvis_tz", (0, 0, 1))):
        joint(name, "slide", axis)
    hinge("pelvis_tilt", (0, 0, 1))
    hinge("pelvis_list", (1, 0, 0))
    hinge("pelvis_rotation", (0, 1, 0))
    _inertial(x, pelvis)
    x.leaf("geom", name="pelvis_geom", type="ellipsoid", pos="-0.07 0 0", size="0.07 0.07 0.12")
    sites_of("pelvis")

    # torso (lumbar_extension locked at its default value)
    back = joints["back"]
    lumbar = coords["lumbar_extension"]["default_value"]
    x.open(
        "body", name="torso", pos=vec(back["location_in_parent"]),
        quat=vec([math.cos(lumbar / 2), 0, 0, math.sin(lumbar / 2)]),
    )  # fmt: skip
    _inertial(x, bodies["torso"])
    x.leaf("geom", name="torso_geom", type="capsule", fromto="-0.03 0.05 0 -0.03 0.45 0", size="0.1")
    x.open("body", name="head", pos=vec(joints["back_0"]["location_in_parent"]))
    x.leaf("geom", name="head_geom", type="sphere", pos="0 0.07 0", size="0.09")
    x.close("body")
    x.close("body")

    for side in "rl":
        s = 1 if side == "r" else -1
        hip = joints[f"hip_{side}"]
        x.open("body", name=f"femur_{side}", pos=vec(hip["location_in_parent"]))
        hinge(f"hip_flexion_{side}", (0, 0, 1))
        hinge(f"hip_adduction_{side}", (s, 0, 0))
        _inertial(x, bodies[f"femur_{side}"])
        x.leaf("geom", name=f"femur_{side}_geom", type="capsule", fromto="0 -0.02 0 0 -0.38 0", size="0.035")
        sites_of(f"femur_{side}")

        x.comment("knee: OpenSim's spline translations approximated by a fitted fixed hinge axis")
        x.open("body", name=f"tibia_{side}", pos=vec([*knee["tibia_pos"], 0]))
        hinge(f"knee_angle_{side}", (0, 0, 1), pos=[*knee["hinge_pos"], 0])
        _inertial(x, bodies[f"tibia_{side}"])
        x.leaf("geom", name=f"tibia_{side}_geom", type="capsule", fromto="0 -0.03 0 0 -0.4 0", size="0.03")
        sites_of(f"tibia_{side}")

        ankle = joints[f"ankle_{side}"]
        x.open("body", name=f"talus_{side}", pos=vec(ankle["location_in_parent"]))
        hinge(f"ankle_angle_{side}", (0, 0, 1))
        _inertial(x, bodies[f"talus_{side}"])
        sites_of(f"talus_{side}")

        sub = joints[f"subtalar_{side}"]
        x.open("body", name=f"calcn_{side}", pos=vec(sub["location_in_parent"]))
        _inertial(x, bodies[f"calcn_{side}"])
        x.leaf(
            "geom", name=f"calcn_{side}_geom", type="box", pos=vec(mirror([0.09, 0.0, 0.0], side)),
            size="0.1 0.015 0.04",
        )  # fmt: skip
        sites_of(f"calcn_{side}")
        mtp = joints[f"mtp_{side}"]
        _contact_spheres(x, spheres, hc, f"calcn_{side}")
        x.open("body", name=f"toes_{side}", pos=vec(mtp["location_in_parent"]))
        _inertial(x, bodies[f"toes_{side}"])
        x.leaf("geom", name=f"toes_{side}_geom", type="box", pos="0.03 -0.005 0", size="0.03 0.01 0.045")
        sites_of(f"toes_{side}")
        _contact_spheres(x, spheres, hc, f"toes_{side}")
        x.close("body")  # toes
        x.close("body")  # calcn
        x.close("body")  # talus
        x.close("body")  # tibia
        x.close("body")  # femur
    x.close("body")  # pelvis
    x.close("body")  # ground
    x.close("worldbody")

    x.open("tendon")
    for side in "rl":
        for m in MUSCLE_ORDER:
            name = f"{m}_{side}"
            x.open("spatial", name=name)
            for el in _path(muscles, fitted, m, side):
                x.leaf("site", site=el["name"])
            x.close("spatial")
    x.close("tendon")

    x.open("actuator")
    for side in "rl":
        for m in MUSCLE_ORDER:
            name = f"{m}_{side}"
            eff = dict(effective[name])
            mus = muscles[name]
            for key in ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
                        "pennation_angle_at_optimal", "max_contraction_velocity"):  # fmt: skip
                eff[key] = mus[key]
            x.leaf("general", name=name, tendon=name, user=vec([eff[k] for k in MUSCLE_USER_FIELDS]))
    x.close("actuator")

    x.open("keyframe")
    x.comment("L2M2019 reset pose: pelvis height 0.94 m, every angle 0")
    qpos = [coords[name]["default_value"] if name == "pelvis_ty" else 0 for name in joint_names]
    x.leaf("key", name="l2m2019_reset", qpos=vec(qpos))
    x.close("keyframe")
    x.close("mujoco")
    return "\n".join(x.lines) + "\n"


def _contact_spheres(x: _Xml, spheres: dict, hc: dict, body: str):
    for name, g in spheres.items():
        if g["body"] == body:
            p = hc[name]
            x.leaf(
                "site", name=name, type="sphere", pos=vec(g["location"]), size=fmt(g["radius"]),
                group="2", rgba="0.2 0.6 0.2 0.4", user=vec([p[k] for k in CONTACT_USER_FIELDS]),
            )  # fmt: skip


def _path(muscles: dict, fitted: dict, muscle: str, side: str) -> list[dict]:
    """Path sites of one muscle: the .osim points, or the fitted path where one exists."""
    name = f"{muscle}_{side}"
    spec = fitted.get(muscle)
    if spec is not None:
        return [
            {"name": f"{name}-S{k + 1}", "body": _side_body(el["body"], side), "pos": mirror(el["pos"], side)}
            for k, el in enumerate(spec["path"])
        ]
    out = []
    for k, p in enumerate(muscles[name]["path_points"]):
        if p["type"] != "PathPoint":
            raise ValueError(f"{name}: {p['type']} needs a fitted representation in path_fit.json")
        out.append({"name": f"{name}-S{k + 1}", "body": p["body"], "pos": p["location"]})
    return out


def _side_body(body: str, side: str) -> str:
    return body if body == "pelvis" else body[: -len("_r")] + f"_{side}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare with the committed files, write nothing")
    parser.add_argument("--out-dir", type=Path, default=MODELS["3d"].parent, help="where the model files go")
    args = parser.parse_args(argv)
    stale = []
    for model, muscle_paths in itertools.product(MODELS, MUSCLE_PATHS):
        asset = model_file(model, muscle_paths)
        out, text = args.out_dir / asset.name, build(model=model, muscle_paths=muscle_paths)
        if args.check:
            if not (out.exists() and out.read_text() == text):
                stale.append(out)
                print(f"{out} differs from the generator's output")
            continue
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text)
        print(f"wrote {out}")
    if args.check and not stale:
        print("up to date")
    return 1 if stale else 0


if __name__ == "__main__":
    sys.exit(main())

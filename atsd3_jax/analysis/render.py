"""Offscreen video of a rollout: ``mujoco.Renderer`` with a tracking camera, muscles coloured by
activation (blue = 0 to red = 1), and with an exoskeleton a sphere at each actuated joint whose
colour and size give its torque (``torque_colors``: grey at 0, orange towards +peak (flexion /
dorsiflexion), purple towards -peak; radius 2 to 6 cm with |torque| / peak), written with mediapy.

MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` when ``mujoco`` is first imported. Headless
machines need EGL (``apt install libegl1 libgl1-mesa-dri``: Mesa's software EGL works without a
GPU) or OSMesa (``apt install libosmesa6``). ``envs`` sets ``MUJOCO_GL=egl`` when it is unset and
there is no display; ``atsd3 render`` tries EGL, then OSMesa, before it imports MuJoCo. The MP4
encoder is ffmpeg: the one on PATH, else the binary of the ``imageio-ffmpeg`` wheel.
"""

from __future__ import annotations

import copy
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from atsd3_jax.errors import RenderError

BACKENDS = ("egl", "osmesa")
INSTALL_HINT = (
    "install an offscreen OpenGL backend: EGL (Debian/Ubuntu: apt install libegl1 libgl1-mesa-dri; "
    "then MUJOCO_GL=egl) or OSMesa (apt install libosmesa6; then MUJOCO_GL=osmesa)"
)
_PROBE = "import mujoco; c = mujoco.GLContext(16, 16); c.make_current(); c.free()"


def probe_backend(backend: str, timeout_s: float = 60.0) -> bool:
    """Whether MuJoCo can make an offscreen GL context with ``backend`` (in a subprocess)."""
    env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
    try:
        done = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return False
    return done.returncode == 0


def choose_gl_backend() -> str:
    """Set ``MUJOCO_GL`` to the first backend that works (EGL, OSMesa) unless it is set; call it
    before MuJoCo is imported. Raises ``RenderError`` with install instructions if none works."""
    if os.environ.get("MUJOCO_GL"):
        return os.environ["MUJOCO_GL"]
    for backend in BACKENDS:
        if probe_backend(backend):
            os.environ["MUJOCO_GL"] = backend
            os.environ.setdefault("PYOPENGL_PLATFORM", backend)
            return backend
    raise RenderError(f"no OpenGL backend for offscreen rendering (tried {', '.join(BACKENDS)}): {INSTALL_HINT}")


def activation_colors(activation: np.ndarray) -> np.ndarray:
    """RGBA [n, 4] per muscle: blue at activation 0 to red at 1."""
    a = np.clip(np.asarray(activation, np.float64), 0.0, 1.0)[:, None]
    blue, red = np.array([0.15, 0.25, 0.85, 1.0]), np.array([0.9, 0.1, 0.1, 1.0])
    return (1 - a) * blue + a * red


def torque_colors(torque_fraction: np.ndarray) -> np.ndarray:
    """RGBA [n, 4] per exo torque from torque / peak in [-1, 1]: grey at 0, orange at +1, purple at -1."""
    f = np.clip(np.asarray(torque_fraction, np.float64), -1.0, 1.0)[:, None]
    grey, orange, purple = (np.array(c) for c in ([0.6, 0.6, 0.6, 0.9], [1.0, 0.55, 0.0, 0.9], [0.55, 0.1, 0.8, 0.9]))
    return np.where(f >= 0, (1 - f) * grey + f * orange, (1 + f) * grey - f * purple)


class LegRenderer:
    """Frames of the leg at given joint positions and muscle activations (L2M2019 action order)."""

    def __init__(self, env, width: int = 640, height: int = 480, distance: float = 3.0, azimuth: float = 90.0,
                 elevation: float = -15.0):  # fmt: skip
        import mujoco

        self.mujoco = mujoco
        self.model = copy.copy(env.mj_model)  # a copy: colours and sizes change here, not in the env's model
        self.model.tendon_width[:] = np.maximum(self.model.tendon_width, 0.006)
        self.data = mujoco.MjData(self.model)
        self.model.vis.global_.offwidth = max(self.model.vis.global_.offwidth, width)
        self.model.vis.global_.offheight = max(self.model.vis.global_.offheight, height)
        try:
            self.renderer = mujoco.Renderer(self.model, height, width)
        except Exception as e:  # mujoco raises several types when no GL context can be made
            raise RenderError(f"MuJoCo could not render (MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}): {e}; "
                              f"{INSTALL_HINT}") from e  # fmt: skip
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        self.camera.trackbodyid = self.model.body("pelvis").id
        self.camera.distance, self.camera.azimuth, self.camera.elevation = distance, azimuth, elevation
        # the tendon of each muscle, in the env's action order (activation index k)
        self.tendon_of_action = self.model.actuator_trnid[env.action_actuators, 0]
        # the exoskeleton's joints ([2 legs, 3 joints] torque grid of ``gait_record``) and peaks
        exo = getattr(env, "exo", None)
        self.exo_joints: list[tuple[int, int, int, float]] = []  # (leg, joint, MuJoCo joint id, peak)
        if exo is not None:
            from envs.exoskeleton import coordinate
            from envs.patient_config import EXO_JOINTS, SIDES

            for (side, joint), peak in zip(env.config.exo.actuators, exo.peak, strict=True):
                jid = self.model.joint(coordinate(side, joint)).id
                self.exo_joints.append((SIDES.index(side), EXO_JOINTS.index(joint), jid, float(peak)))

    def frame(self, qpos: np.ndarray, activation: np.ndarray | None = None,
              exo_torque: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
        """One frame; ``exo_torque`` [2 legs, 3 joints] (N m, ``gait_record``'s) adds the torque markers."""
        self.data.qpos[:] = qpos
        self.mujoco.mj_forward(self.model, self.data)
        if activation is not None:
            self.model.tendon_rgba[self.tendon_of_action] = activation_colors(activation)
        self.renderer.update_scene(self.data, camera=self.camera)
        if exo_torque is not None and self.exo_joints:
            self._torque_markers(np.asarray(exo_torque))
        return self.renderer.render().copy()

    def _torque_markers(self, exo_torque: np.ndarray) -> None:
        scene, mj = self.renderer.scene, self.mujoco
        fractions = np.array([exo_torque[leg, joint] / peak for leg, joint, _, peak in self.exo_joints])
        for (_, _, jid, _), fraction, rgba in zip(self.exo_joints, fractions, torque_colors(fractions), strict=True):
            if scene.ngeom >= scene.maxgeom:
                return
            radius = 0.02 + 0.04 * min(abs(float(fraction)), 1.0)
            mj.mjv_initGeom(scene.geoms[scene.ngeom], mj.mjtGeom.mjGEOM_SPHERE, np.array([radius, 0.0, 0.0]),
                            self.data.xanchor[jid].copy(), np.eye(3).ravel(), rgba.astype(np.float32))  # fmt: skip
            scene.ngeom += 1

    def close(self) -> None:
        self.renderer.close()


def frames_from_record(env, record: dict[str, np.ndarray], episode: int = 0, fps: int = 30, width: int = 640,
                       height: int = 480) -> list[np.ndarray]:  # fmt: skip
    """Video frames at ``fps`` of one episode of a recorded rollout, up to its fall."""
    alive = np.asarray(record["alive"])[:, episode]
    last = len(alive) if alive.all() else int(np.argmin(alive)) + 1
    every = max(1, round(1.0 / (fps * env.dt)))
    renderer = LegRenderer(env, width, height)
    try:
        exo = record.get("exo_torque")
        return [renderer.frame(record["qpos"][t, episode], record["activation"][t, episode],
                               None if exo is None else exo[t, episode]) for t in range(0, last, every)]  # fmt: skip
    finally:
        renderer.close()


def write_video(path: str | Path, frames: list[np.ndarray], fps: int) -> Path:
    """Write frames with mediapy (MP4/GIF by the suffix)."""
    import mediapy

    if shutil.which("ffmpeg") is None:
        import imageio_ffmpeg

        mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    mediapy.write_video(path, frames, fps=fps)
    return path

"""``atsd3 opensim RUN``: a run's whole controller in OpenSim's L2M2019Env, beside the same episode here.

The controller is ``load_policy``'s (the reflex base, the residual and the action repeat folded in,
``atsd3_jax.agents.controller``); it acts in OpenSim 4.6 through osim-rl 3.0.11's ``L2M2019Env``,
which runs in a process of its own on the OpenSim venv's Python (``make opensim``;
``atsd3_jax/analysis/opensim_worker.py``), one JSON line each way per 10 ms step. Episode k starts
both sims from the project env's reset with key k, as ``atsd3 evaluate``'s episode k
(``env.init_qpos_noise`` perturbs its joint angles; the same coordinates and speeds are set in
OpenSim, its muscles re-equilibrated), with
the run's model (planar or 3-D), ``init_pose`` and difficulty 0 (at higher difficulties each env draws
its own target field, so the episodes would differ).

Per episode: survival (s), distance (pelvis x, m), speed, and the RMSE in degrees between the two
sims' joint angles over the steps both are up. ``RUN/eval/opensim.json`` keeps the figures.
"""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
from collections.abc import Callable
from pathlib import Path

import jax
import numpy as np

from atsd3_jax.analysis.records import write_json
from atsd3_jax.errors import EvaluationError

ROOT = Path(__file__).resolve().parents[2]
WORKER = Path(__file__).with_name("opensim_worker.py")
DEFAULT_PYTHON = ROOT / ".venv-opensim" / "bin" / "python"
TRANSLATIONS = ("pelvis_tx", "pelvis_ty", "pelvis_tz")
OSIM_RL_SECONDS = 10.0  # L2M2019Env's episode limit at difficulty 0 (1,000 steps of 10 ms)
FIRST_S = 1.0  # s: the RMSE over the first second as well as over the whole common time
EPISODE_SEED = 0  # the episodes' keys, as atsd3 evaluate's rollouts (record_rollout's default)


def opensim_python() -> Path:
    """The OpenSim venv's Python: ``$ATSD3_OPENSIM_PYTHON``, else ``.venv-opensim/bin/python`` (``make opensim``)."""
    return Path(os.environ.get("ATSD3_OPENSIM_PYTHON", DEFAULT_PYTHON))


def opensim_available(python: Path | None = None) -> bool:
    """Whether ``python`` (default ``opensim_python()``) exists and imports OpenSim and osim-rl."""
    python = python or opensim_python()
    if not python.is_file():
        return False
    probe = subprocess.run([str(python), "-I", "-c", "import opensim, osim.env"], capture_output=True, timeout=300)
    return probe.returncode == 0


class OpenSimEnv:
    """osim-rl's L2M2019Env in its worker process: ``reset(...)`` and ``step(action)`` return the
    worker's replies (``obs`` [339], ``pelvis`` [3], ``coords`` by ``coordinates``, and ``done``)."""

    def __init__(self, model: str, init_pose, difficulty: int = 0, python: Path | None = None,
                 integrator_accuracy: float | None = None):  # fmt: skip
        python = python or opensim_python()
        if not python.is_file():
            raise EvaluationError(f"no OpenSim Python at {python}: run `make opensim` (its own venv, "
                                  ".venv-opensim), or set ATSD3_OPENSIM_PYTHON")  # fmt: skip
        self._log = tempfile.TemporaryFile("w+")  # OpenSim's and osim-rl's prints: a pipe would fill and block
        self._process = subprocess.Popen([str(python), "-I", str(WORKER)], stdin=subprocess.PIPE,
                                         stdout=subprocess.PIPE, stderr=self._log, text=True)  # fmt: skip
        setup = {"model": "3D" if model == "3d" else "2D", "difficulty": difficulty,
                 "init_pose": list(init_pose) or None, "integrator_accuracy": integrator_accuracy}  # fmt: skip
        self.coordinates = self._ask(setup)["coordinates"]

    def _ask(self, message: dict) -> dict:
        try:
            self._process.stdin.write(json.dumps(message) + "\n")
            self._process.stdin.flush()
            line = self._process.stdout.readline()
        except BrokenPipeError:
            line = ""
        if not line:
            self._process.wait(timeout=60)
            self._log.seek(0)
            error = self._log.read()[-3000:]
            raise EvaluationError(f"the OpenSim worker stopped (exit {self._process.returncode}):\n{error}")
        return json.loads(line)

    def reset(
        self, coordinates: dict[str, float], speeds: dict[str, float], seed: int = 0, probe: bool = False
    ) -> dict:
        """``probe``: the reply carries the worker's whole state as well (``opensim_worker._probe``)."""
        return self._ask({"reset": {"seed": seed, "coordinates": coordinates, "speeds": speeds}, "probe": probe})

    def step(self, action: np.ndarray, probe: bool = False) -> dict:
        return self._ask({"action": [float(a) for a in action], "probe": probe})

    def moment_arms(self, coordinates: list[str]) -> dict[str, dict[str, float]]:
        """Each muscle's moment arm (m) about each of ``coordinates`` in the worker's current state."""
        return self._ask({"moment_arms": list(coordinates)})["moment_arms"]

    def dynamics(self) -> dict:
        """The worker's mass matrix and inertial forces by mobility, and each coordinate's mobility index."""
        return self._ask({"dynamics": True})

    def set_state(self, y: list[float], time: float) -> dict:
        """The model put in state vector ``y`` (a probe's) at ``time``, its integrator started there."""
        return self._ask({"set_state": {"y": list(y), "time": time}})

    def close(self) -> None:
        if self._process.poll() is None:
            try:
                self._process.stdin.write(json.dumps({"close": True}) + "\n")
                self._process.stdin.close()
                self._process.wait(timeout=60)
            except (BrokenPipeError, subprocess.TimeoutExpired):
                self._process.kill()
        self._log.close()

    def __enter__(self) -> OpenSimEnv:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _policy_actor(policy, episodes: int, seed: int):
    """``(start(i), act(obs))``: the policy driving one episode i (of ``episodes`` with ``seed``) step by
    step, as ``record_rollout`` drives the batch (a stateless policy's attention pairs: episode i's row
    of step t's draw with ``fold_in(PRNGKey(seed), t)``)."""
    key = jax.random.PRNGKey(seed)
    state: dict = {}

    def start(i: int) -> None:
        state.update(i=i, t=0, carry=policy.initial_carry(1))

    def act(obs: np.ndarray) -> np.ndarray:
        batch = np.asarray(obs, np.float32)[None]
        if policy.stateful:
            state["carry"], action = policy.step(state["carry"], batch)
        else:
            pairs = policy.sample_pairs(jax.random.fold_in(key, state["t"]), episodes)
            pairs = None if pairs is None else jax.tree.map(lambda x: x[state["i"] : state["i"] + 1], pairs)
            action = policy.apply(policy.params, batch, pairs)
        state["t"] += 1
        return np.asarray(action)[0]

    return start, act


def _steps_up(alive: np.ndarray) -> int:
    """The steps before the first one not alive (all of them when the episode never fell)."""
    return len(alive) if alive.all() else int(np.argmin(alive))


def _episode_figures(alive: np.ndarray, x: np.ndarray, x0: float, dt: float) -> dict:
    """survival (s), distance (m) and speed (m/s) of one episode from its per-step alive flags and
    pelvis x after each step, starting at ``x0``."""
    up = _steps_up(alive)
    survival = up * dt
    distance = float(x[up - 1] - x0) if up else 0.0
    return {"survival_s": survival, "distance_m": distance, "speed_m_s": distance / survival if survival else 0.0,
            "walked": bool(alive.all())}  # fmt: skip


def compare_run(run_dir: str | Path, checkpoint=None, seconds: float = 10.0, episodes: int = 1, seed: int = 0,
                python: Path | None = None, log: Callable[[str], None] = print) -> dict:  # fmt: skip
    """Run the whole controller of ``run_dir``'s seed ``seed`` for ``episodes`` x ``seconds`` in OpenSim and
    here (episode k from key k of ``PRNGKey(0)``'s split, as ``atsd3 evaluate``'s episodes); write and
    return ``RUN/eval/opensim.json`` (per episode and in sum, see the module docstring)."""
    from atsd3_jax.analysis.evaluation import gait_env, record_rollout
    from atsd3_jax.training.run import load_policy
    from envs.leg_model import COORDINATES, PLANAR_LOCKED_COORDINATES

    if episodes < 1 or not 0 < seconds <= OSIM_RL_SECONDS:
        raise EvaluationError(f"need episodes >= 1 and 0 < seconds <= {OSIM_RL_SECONDS:g} (osim-rl's time limit at "
                              f"difficulty 0), got {episodes} and {seconds}")  # fmt: skip
    policy = load_policy(run_dir, seed=seed, checkpoint=checkpoint)
    env_config = policy.config.env
    if policy.config.env_name != "l2m2019":
        raise EvaluationError(f"atsd3 opensim runs the L2M2019 leg; this run trained on {policy.config.env_name!r}")
    if env_config.difficulty != 0:
        raise EvaluationError(f"atsd3 opensim compares one episode in both sims, which needs difficulty 0 (this run: "
                              f"{env_config.difficulty}; each env draws its own target field)")  # fmt: skip
    if env_config.patient.name != "healthy" or env_config.exo.enabled:
        raise EvaluationError("atsd3 opensim runs osim-rl's healthy leg without an exoskeleton")
    sim = OpenSimEnv(env_config.model, env_config.init_pose, env_config.difficulty, python)  # fails fast
    env = gait_env(policy)
    steps = max(1, int(np.ceil(seconds / env.dt - 1e-9)))
    log(f"the project's env: {episodes} episode(s) x {steps * env.dt:g} s ...")
    ours = record_rollout(policy, episodes, seconds, EPISODE_SEED)
    starts = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(EPISODE_SEED), episodes))
    start_q = np.asarray(jax.vmap(env.coordinates)(starts.data.qpos))
    start_v = np.asarray(jax.vmap(env.coordinates)(starts.data.qvel))
    our_coords = np.asarray(jax.vmap(jax.vmap(env.coordinates))(ours["qpos"]))  # [T, B, 14]
    locked = set(PLANAR_LOCKED_COORDINATES) if env_config.model != "3d" else set()
    free = [c for c in COORDINATES if c not in locked]
    angles = [c for c in free if c not in TRANSLATIONS]
    start, act = _policy_actor(policy, episodes, EPISODE_SEED)
    rows = []
    log(f"OpenSim: {episodes} episode(s) x {steps * env.dt:g} s, one after the other ...")
    with sim:
        column = {name: sim.coordinates.index(name) for name in free}
        for i in range(episodes):
            reply = sim.reset({c: float(start_q[i, COORDINATES.index(c)]) for c in free},
                              {c: float(start_v[i, COORDINATES.index(c)]) for c in free}, seed=i)  # fmt: skip
            start(i)
            coords, alive, pelvis_x = [], [], []
            for _ in range(steps):
                reply = sim.step(act(reply["obs"]))
                up = reply["pelvis"][1] >= env_config.termination_height
                coords.append([reply["coords"][column[c]] for c in free])
                alive.append(up)
                pelvis_x.append(reply["pelvis"][0])
                if reply["done"] or not up:
                    break
            theirs = np.asarray(coords)
            their_alive = np.zeros(steps, bool)
            their_alive[: len(alive)] = alive
            x = np.full(steps, pelvis_x[-1])
            x[: len(pelvis_x)] = pelvis_x
            mine_alive, x0 = ours["alive"][:, i], float(start_q[i, COORDINATES.index("pelvis_tx")])
            both = min(_steps_up(their_alive), _steps_up(mine_alive))
            idx = [COORDINATES.index(c) for c in angles]
            diff = np.degrees(theirs[:both, [free.index(c) for c in angles]] - our_coords[:both, i][:, idx])
            rmse = np.sqrt((diff**2).mean(0)) if both else np.full(len(angles), np.nan)
            first = diff[: round(FIRST_S / env.dt)]  # before the two sims' gaits drift out of phase
            row = {"episode": i, "opensim": _episode_figures(their_alive, x, x0, env.dt),
                   "here": _episode_figures(mine_alive, ours["pelvis_xy"][:, i, 0], x0, env.dt),
                   "common_s": both * env.dt, "joint_rmse_deg": float(np.sqrt((diff**2).mean())) if both else None,
                   "joint_rmse_deg_first_s": float(np.sqrt((first**2).mean())) if both else None,
                   "joint_rmse_deg_by_coordinate": dict(zip(angles, map(float, rmse), strict=True))}  # fmt: skip
            rows.append(row)
            log(_format_row(row))
    summary = {
        "run": str(run_dir), "checkpoint": checkpoint, "seconds": steps * env.dt, "episodes": episodes, "seed": seed,
        "model": env_config.model, "init_qpos_noise": env_config.init_qpos_noise,
        "walked_opensim": sum(r["opensim"]["walked"] for r in rows),
        "walked_here": sum(r["here"]["walked"] for r in rows),
        "joint_rmse_deg_mean": _mean([r["joint_rmse_deg"] for r in rows]),
        "joint_rmse_deg_first_s_mean": _mean([r["joint_rmse_deg_first_s"] for r in rows]), "episodes_rows": rows,
    }  # fmt: skip
    log(f"walked the whole {summary['seconds']:g} s: {summary['walked_opensim']} of {episodes} in OpenSim, "
        f"{summary['walked_here']} of {episodes} here; "
        f"joint-angle RMSE {summary['joint_rmse_deg_mean']:.2f} deg")  # fmt: skip
    out = Path(run_dir) / "eval" / "opensim.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    write_json(out, summary)
    log(f"wrote {out}")
    return summary


def _mean(values) -> float:
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else float("nan")


def _format_row(row: dict) -> str:
    o, h = row["opensim"], row["here"]
    rmse = "n/a" if row["joint_rmse_deg"] is None else f"{row['joint_rmse_deg']:.2f}"
    return (f"episode {row['episode']}: OpenSim {o['survival_s']:5.2f} s {o['distance_m']:6.2f} m "
            f"{o['speed_m_s']:4.2f} m/s"
            f" | here {h['survival_s']:5.2f} s {h['distance_m']:6.2f} m {h['speed_m_s']:4.2f} m/s"
            f" | joint RMSE {rmse} deg over {row['common_s']:.2f} s"
            f" ({row['joint_rmse_deg_first_s'] or float('nan'):.2f} over the first {FIRST_S:g} s)")  # fmt: skip

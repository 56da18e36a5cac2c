"""OpenSim's L2M2019Env in a process of its own, driven over stdin / stdout (``atsd3 opensim``).

Run by the OpenSim venv's Python (``make opensim``: OpenSim 4.6, osim-rl 3.0.11 with its one fix for
4.6), as ``python -I opensim_worker.py``: it imports nothing of this project, so osim-rl's own
top-level ``envs`` package never meets ours. One JSON object per line each way:

- first line in: ``{"model": "3D" | "2D", "difficulty": 0, "init_pose": [12 values] | null,
  "integrator_accuracy": 5e-5}``; out: ``{"ready": true, "coordinates": [...]}``;
- ``{"reset": {"seed": int, "coordinates": {name: value}, "speeds": {name: value}}}``: osim-rl's
  ``reset(init_pose=...)``, then the given coordinate values and speeds (a perturbed start), the
  muscles re-equilibrated as reset does; out: ``{"obs": [339], "pelvis": [x, y, z], "coords": [...]}``;
- ``{"action": [22 excitations]}``: one ``env.step``; out: the same fields and ``"done"``, ``"reward"``;
- ``{"close": true}`` ends the process.

``python -I opensim_worker.py --patch-osim-rl`` applies osim-rl 3.0.11's one change for OpenSim 4.6
(``make opensim`` runs it): ``prescribeControlForActuator`` takes the actuator's name, not its index.

osim-rl prints to stdout, so the protocol writes to a private copy of the original stdout and
everything else goes to stderr.
"""

import json
import os
import sys

OSIM_RL_CALL = "self.brain.prescribeControlForActuator(j, func)"
OSIM_RL_FIX = "self.brain.prescribeControlForActuator(self.muscleSet.get(j).getName(), func)"


def patch_osim_rl() -> int:
    """Rewrite the installed osim-rl's one OpenSim 4.5-only call (idempotent)."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.find_spec("osim")
    if spec is None or not spec.submodule_search_locations:
        print("osim-rl is not installed in this Python", file=sys.stderr)
        return 1
    source = Path(next(iter(spec.submodule_search_locations))) / "env" / "osim.py"
    text = source.read_text()
    if OSIM_RL_FIX in text:
        return 0
    if text.count(OSIM_RL_CALL) != 1:
        print(f"{source}: expected osim-rl 3.0.11's call {OSIM_RL_CALL!r} once", file=sys.stderr)
        return 1
    source.write_text(text.replace(OSIM_RL_CALL, OSIM_RL_FIX))
    return 0


def _protocol_out():
    """A text stream on the original stdout; fd 1 (osim-rl's and OpenSim's prints) goes to stderr."""
    out = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)
    return out


def _observe(env, names: list[str]) -> dict:
    model = env.osim_model
    coordinates = model.model.getCoordinateSet()
    state = model.state
    desc = env.get_state_desc()
    return {
        "obs": [float(x) for x in env.get_observation()],
        "pelvis": [float(x) for x in desc["body_pos"]["pelvis"]],
        "coords": [float(coordinates.get(name).getValue(state)) for name in names],
    }


def _reset(env, names: list[str], init_pose, seed: int, values: dict, speeds: dict) -> dict:
    """osim-rl's reset, then a perturbed start: the given coordinates and speeds, muscles equilibrated."""
    import numpy as np

    env.reset(seed=seed, init_pose=init_pose, obs_as_dict=False)
    model = env.osim_model
    if values or speeds:
        state = model.get_state()
        coordinates = model.model.getCoordinateSet()
        for name, value in values.items():
            coordinates.get(name).setValue(state, float(value), False)
        for name, value in speeds.items():
            coordinates.get(name).setSpeedValue(state, float(value))
        model.set_state(state)
        model.model.equilibrateMuscles(model.state)
        model.state.setTime(0)
        model.istep = 0
        model.reset_manager()
        model.state_desc_istep = None  # the cached description is of the unperturbed start
        env.vtgt.reset(version=env.difficulty, seed=seed)
        desc = env.get_state_desc()
        pose = np.array([desc["body_pos"]["pelvis"][0], -desc["body_pos"]["pelvis"][2],
                         desc["joint_pos"]["ground_pelvis"][2]])  # fmt: skip
        env.v_tgt_field, env.flag_new_v_tgt_field = env.vtgt.update(pose)
    return _observe(env, names)


def _step(env, action) -> dict:
    """One ``env.step``: ``done`` and ``reward``. At the time limit osim-rl 3.0.11's round-1 reward
    reads ``reward_footstep_0``, which only a footstep in that same step defines; the step itself is
    done by then (integrated, observed), so the episode ends there, its last reward unknown (NaN)."""
    try:
        _, reward, done, _ = env.step(action, obs_as_dict=False)
    except UnboundLocalError:
        if env.osim_model.istep < env.spec.timestep_limit:
            raise
        return {"done": True, "reward": float("nan")}
    return {"done": bool(done), "reward": float(reward)}


def main() -> int:
    out = _protocol_out()
    setup = json.loads(sys.stdin.readline())
    from osim.env import L2M2019Env

    env = L2M2019Env(visualize=False, integrator_accuracy=setup.get("integrator_accuracy", 5e-5),
                     difficulty=setup["difficulty"])  # fmt: skip
    if setup["model"] != "3D":
        env.change_model(model="2D", difficulty=setup["difficulty"])
    coordinates = env.osim_model.model.getCoordinateSet()
    names = [coordinates.get(i).getName() for i in range(coordinates.getSize())]
    init_pose = setup.get("init_pose") or None
    out.write(json.dumps({"ready": True, "coordinates": names}) + "\n")
    for line in sys.stdin:
        message = json.loads(line)
        if message.get("close"):
            break
        if "reset" in message:
            r = message["reset"]
            reply = _reset(env, names, init_pose, int(r.get("seed", 0)), r.get("coordinates", {}), r.get("speeds", {}))
        else:
            reply = {**_step(env, message["action"]), **_observe(env, names)}
        out.write(json.dumps(reply) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(patch_osim_rl() if sys.argv[1:] == ["--patch-osim-rl"] else main())

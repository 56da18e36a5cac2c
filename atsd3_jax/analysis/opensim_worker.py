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
- ``{"set_state": {"y": [the state vector], "time": t}}``: the model put in a state a probe reported
  (its integrator started afresh there), for open-loop comparisons from OpenSim's own states; out:
  ``{"time": t}``;
- ``{"moment_arms": [coordinate names]}``: each muscle's moment arm (m) about each of those coordinates
  in the current state; out: ``{"moment_arms": {muscle: {coordinate: r}}}``;
- ``{"dynamics": true}``: the mass matrix and the velocity-dependent inertial forces (Coriolis,
  centrifugal, gyroscopic) in the current state, by mobility, and each coordinate's mobility index;
  out: ``{"mass_matrix": [[...]], "inertial_forces": [...], "u_index": {coordinate: i}}``;
- ``"probe": true`` in a reset or action message adds ``"probe"`` to its reply: the whole state after it
  (the state vector; every coordinate's value, speed and acceleration; each muscle's activation,
  fibre, tendon and muscle-tendon lengths and tendon force; each foot's Hunt-Crossley force and torque
  on the ground and on each foot body; the time), for ``benchmarks/sim_step_agreement.py``;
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


def _realized(env, stage: str):
    """The model, its current state realised to ``stage`` ("Position", "Velocity", "Acceleration"; no
    state variable changes), and its coordinate set and muscles."""
    model = env.osim_model.model
    state = env.osim_model.state
    getattr(model, f"realize{stage}")(state)
    return model, state, model.getCoordinateSet(), model.getMuscles()


def _probe(env, names: list[str]) -> dict:
    """The state as it stands, realised to accelerations."""
    model, state, coordinates, muscles = _realized(env, "Acceleration")
    forces = model.getForceSet()
    feet = {}
    for foot in ("foot_r", "foot_l"):  # {body: [force X Y Z, torque X Y Z]} in ground, on the ground and each foot body
        force = forces.get(foot)
        labels, values = force.getRecordLabels(), force.getRecordValues(state)
        for j in range(0, labels.getSize(), 6):
            body = labels.get(j).split(".")[1]
            feet.setdefault(foot, {})[body] = [float(values.get(j + i)) for i in range(6)]
    by_muscle = [muscles.get(i) for i in range(muscles.getSize())]
    y = state.getY()
    return {
        "time": float(state.getTime()),
        "y": [float(y.get(i)) for i in range(y.size())],
        "q": {n: float(coordinates.get(n).getValue(state)) for n in names},
        "u": {n: float(coordinates.get(n).getSpeedValue(state)) for n in names},
        "udot": {n: float(coordinates.get(n).getAccelerationValue(state)) for n in names},
        "activation": {m.getName(): float(m.getActivation(state)) for m in by_muscle},
        "fiber_length": {m.getName(): float(m.getFiberLength(state)) for m in by_muscle},
        "tendon_force": {m.getName(): float(m.getTendonForce(state)) for m in by_muscle},
        "tendon_length": {m.getName(): float(m.getTendonLength(state)) for m in by_muscle},
        "mtu_length": {m.getName(): float(m.getLength(state)) for m in by_muscle},
        "feet": feet,
    }


def _set_state(env, y: list[float], time: float) -> dict:
    """Put the model in state vector ``y`` at ``time`` and start its integrator there."""
    import opensim

    model = env.osim_model
    state = model.get_state()
    vector = opensim.Vector(len(y), 0.0)
    for i, value in enumerate(y):
        vector.set(i, float(value))
    state.setY(vector)
    state.setTime(float(time))
    model.set_state(state)
    model.istep = round(time / model.stepsize)  # osim-rl's set_state floors, which can miss by one
    model.state_desc_istep = None
    return {"time": float(model.state.getTime())}


def _moment_arms(env, names: list[str]) -> dict:
    _, state, coordinates, muscles = _realized(env, "Position")
    out = {}
    for i in range(muscles.getSize()):
        muscle = muscles.get(i)
        out[muscle.getName()] = {n: float(muscle.computeMomentArm(state, coordinates.get(n))) for n in names}
    return {"moment_arms": out}


def _dynamics(env, names: list[str]) -> dict:
    import opensim

    model, state, coordinates, _ = _realized(env, "Velocity")
    matter = model.getMatterSubsystem()
    nu = state.getNU()
    mass = opensim.Matrix(nu, nu)
    matter.calcM(state, mass)
    residual = opensim.Vector(nu, 0.0)
    no_body_forces = opensim.VectorOfSpatialVec(
        model.getBodySet().getSize() + 1,  # the bodies and ground
        opensim.SpatialVec(opensim.Vec3(0), opensim.Vec3(0)),
    )
    # M udot + inertial forces - applied forces, with udot and the applied forces 0: the inertial forces
    matter.calcResidualForceIgnoringConstraints(state, opensim.Vector(nu, 0.0), no_body_forces,
                                                opensim.Vector(nu, 0.0), residual)  # fmt: skip
    probe = opensim.State(state)
    u_index = {}
    for name in names:  # the mobility each coordinate's speed lands in
        probe.updU().setToZero()
        coordinates.get(name).setSpeedValue(probe, 1.0)
        u = probe.getU()
        u_index[name] = max(range(nu), key=lambda i: abs(u.get(i)))
    return {"mass_matrix": [[float(mass.get(i, j)) for j in range(nu)] for i in range(nu)],
            "inertial_forces": [float(residual.get(i)) for i in range(nu)], "u_index": u_index}  # fmt: skip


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

    env = L2M2019Env(visualize=False, integrator_accuracy=setup.get("integrator_accuracy") or 5e-5,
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
        elif "dynamics" in message:
            reply = _dynamics(env, names)
        elif "moment_arms" in message:
            reply = _moment_arms(env, message["moment_arms"])
        elif "set_state" in message:
            reply = _set_state(env, message["set_state"]["y"], message["set_state"]["time"])
        else:
            reply = {**_step(env, message["action"]), **_observe(env, names)}
        if message.get("probe"):
            reply["probe"] = _probe(env, names)
        out.write(json.dumps(reply) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(patch_osim_rl() if sys.argv[1:] == ["--patch-osim-rl"] else main())

"""Why the 3-D reflex walker falls: the pelvis yaw over each stride and the yaw rate before a fall.

Rolls a reflex parameter set on the 3-D leg (difficulty 0, osim-rl's example pose, 0.02 rad of
noise on the initial joint angles, osim-rl's controller with both quirks fixed), ``--episodes``
episodes of 10 s, and reads from each step the pelvis yaw (``pelvis_rotation``, rad) and its rate
(rad/s, the observation's pelvis yaw rate). Per episode it prints the survival, the yaw range over
each right-leg stride (heel strike to heel strike; mean and max over the strides), the median
|yaw rate| while walking and the peak |yaw rate| in the last 0.5 s before the fall; and, to tell a
foot that pivots on the ground from a leg that turns above a planted foot, over each right stance
(its contact's first to last step) the turn of the right foot (``calcn_r``'s heading, from the
recorded poses through MuJoCo's kinematics) and of the pelvis. Writes
``benchmarks/results/yaw_diagnosis.json`` (or ``--out``).

    python benchmarks/yaw_diagnosis.py                                    # params_3D_cmaes
    python benchmarks/yaw_diagnosis.py --params benchmarks/results/reflex/r3d_steer2/params_best.txt \
        --controller 3d_steer --out benchmarks/results/yaw_diagnosis_steer.json

``--transition-velocity V`` (a counterfactual, not the model: OpenSim's is 0.1 m/s) sets the feet's
Hunt-Crossley friction transition velocity, below which friction is a viscous damper (mu f v / V):
with a smaller V the feet grip closer to Coulomb's law and creep less under a yaw torque.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path

import numpy as np

from atsd3_jax.analysis.records import write_json
from atsd3_jax.training.runtime import enable_compilation_cache

ROOT = Path(__file__).resolve().parents[1]
BEFORE_FALL_S = 0.5


def _config(params: str, controller: str, overrides: dict | None = None):
    from atsd3_jax.config import OSIM_RL_INIT_POSE, make_config

    return make_config({**{
        "agent.algorithm": "cmaes", "env.model": "3d", "env.difficulty": 0, "env.gait_reward": False,
        "env.init_pose": list(OSIM_RL_INIT_POSE), "env.init_qpos_noise": 0.02,
        "es.controller": controller, "es.fix_quirks": True, "es.init_params": params,
    }, **(overrides or {})})  # fmt: skip


def headings(mj_model, qpos: np.ndarray, body: str) -> np.ndarray:
    """[T, B] the heading (rad, unwrapped over T) of ``body``'s x axis on the ground at each pose."""
    import mujoco

    data = mujoco.MjData(mj_model)
    index = mj_model.body(body).id
    out = np.zeros(qpos.shape[:2])
    for t, b in np.ndindex(*qpos.shape[:2]):
        data.qpos[:] = qpos[t, b]
        mujoco.mj_kinematics(mj_model, data)
        axis = data.xmat[index].reshape(3, 3)[:, 0]  # the body's x axis (forward) in the world (z up)
        out[t, b] = np.arctan2(axis[1], axis[0])
    return np.unwrap(out, axis=0)


def stance_turns(contact: np.ndarray, foot: np.ndarray, yaw: np.ndarray, steps: int) -> tuple[list, list]:
    """(|foot heading change|, |pelvis yaw change|) over each complete stance (contact on) of one
    episode's first ``steps`` steps."""
    on = contact[:steps].astype(int)
    starts = np.flatnonzero(np.diff(on) == 1) + 1
    ends = np.flatnonzero(np.diff(on) == -1)
    pairs = [(a, ends[ends > a][0]) for a in starts if (ends > a).any()]
    return ([float(abs(foot[b] - foot[a])) for a, b in pairs], [float(abs(yaw[b] - yaw[a])) for a, b in pairs])


def episode_figures(yaw: np.ndarray, yaw_rate: np.ndarray, heel_strike: np.ndarray, alive: np.ndarray,
                    dt: float, foot: np.ndarray | None = None, contact: np.ndarray | None = None) -> dict:  # fmt: skip
    """One episode's figures from its per-step yaw (rad), yaw rate (rad/s), right heel strikes and
    alive flags (and with ``foot`` / ``contact``, the right foot's heading and contact: its turns)."""
    steps = int(alive.sum())
    fell = steps < len(alive)
    strikes = np.flatnonzero(heel_strike[:steps])
    ranges = [float(np.ptp(yaw[a : b + 1])) for a, b in itertools.pairwise(strikes)]
    tail = max(0, steps - round(BEFORE_FALL_S / dt))
    turns = {}
    if foot is not None:
        foot_turn, pelvis_turn = stance_turns(contact, foot, yaw, steps)
        turns = {"stances": len(foot_turn),
                 "foot_turn_per_stance_mean_rad": float(np.mean(foot_turn)) if foot_turn else None,
                 "pelvis_turn_per_stance_mean_rad": float(np.mean(pelvis_turn)) if pelvis_turn else None}  # fmt: skip
    return {
        **turns,
        "survival_s": steps * dt,
        "fell": bool(fell),
        "strides": len(ranges),
        "yaw_range_per_stride_mean_rad": float(np.mean(ranges)) if ranges else None,
        "yaw_range_per_stride_max_rad": float(np.max(ranges)) if ranges else None,
        "yaw_rate_median_abs_rad_s": float(np.median(np.abs(yaw_rate[:tail]))) if tail else None,
        "yaw_rate_peak_abs_before_fall_rad_s": float(np.max(np.abs(yaw_rate[tail:steps]))) if fell else None,
    }


def _set_transition_velocity(velocity: float) -> None:
    """Make the env load its leg with every contact sphere's friction transition velocity at ``velocity``
    (the exported programs off: their key is the config, which this does not change)."""
    import os

    from envs import l2m2019

    os.environ["ATSD3_JAX_PROGRAM_CACHE"] = "off"
    from envs.contact import CONTACT_SPHERES
    from envs.model.build_mjcf import CONTACT_USER_FIELDS

    load = l2m2019.load_mj_model

    def load_with(*args, **kwargs):
        model = load(*args, **kwargs)
        for name in CONTACT_SPHERES:
            model.site_user[model.site(name).id, CONTACT_USER_FIELDS.index("transition_velocity")] = velocity
        return model

    l2m2019.load_mj_model = load_with


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default="params_3D_cmaes", help="a shipped reflex parameter set or a file")
    parser.add_argument("--controller", default="3d", choices=("3d", "3d_steer", "3d_yaw", "3d_phase"))
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "yaw_diagnosis.json")
    parser.add_argument("overrides", nargs="*", help="config overrides, key=value (e.g. env.assist_damping=[0,0,50])")
    parser.add_argument("--transition-velocity", type=float, help="m/s, the feet's friction transition (what if)")
    args = parser.parse_args()
    enable_compilation_cache()
    if args.transition_velocity is not None:
        _set_transition_velocity(args.transition_velocity)
    import jax

    from atsd3_jax.agents import reflex
    from atsd3_jax.agents.cmaes.checkpoint import reflex_policy
    from atsd3_jax.agents.controller import acting_env
    from atsd3_jax.analysis.evaluation import record_rollout
    from atsd3_jax.cli import parse_overrides

    config = _config(args.params, args.controller, parse_overrides(args.overrides))
    policy = reflex_policy(config, reflex.load_params(args.params))
    env = acting_env(policy)
    t0 = time.perf_counter()
    record = record_rollout(policy, args.episodes, args.seconds)
    wall = time.perf_counter() - t0
    coords = np.asarray(jax.vmap(jax.vmap(env.coordinates))(record["qpos"]))
    yaw = coords[..., env._ci["pelvis_rotation"]]  # [T, B]
    yaw_rate = np.gradient(np.unwrap(yaw, axis=0), env.dt, axis=0)
    contact = record["contact"][..., 0] > 0  # right foot
    strike = np.concatenate([contact[:1] & False, contact[1:] & ~contact[:-1]], axis=0)
    foot = headings(env.mj_model, np.asarray(record["qpos"]), "calcn_r")
    episodes = [episode_figures(yaw[:, b], yaw_rate[:, b], strike[:, b], record["alive"][:, b] > 0, env.dt,
                                foot[:, b], contact[:, b]) for b in range(args.episodes)]  # fmt: skip
    print(f"{args.params} ({args.controller}), {args.episodes} x {args.seconds:g} s, rollout {wall:.1f} s")
    print("episode | survival s | strides | yaw range/stride mean, max (rad) | median |yaw rate| | peak before fall"
          " | per right stance: foot turn, pelvis turn (rad)")  # fmt: skip
    for k, e in enumerate(episodes):
        mean, top = e["yaw_range_per_stride_mean_rad"], e["yaw_range_per_stride_max_rad"]
        peak = e["yaw_rate_peak_abs_before_fall_rad_s"]
        ranges = "-" if mean is None else f"{mean:.2f}, {top:.2f}"
        peak_text = "-" if peak is None else f"{peak:.1f} rad/s"
        turn = e["foot_turn_per_stance_mean_rad"]
        turns = "-" if turn is None else f"{turn:.2f}, {e['pelvis_turn_per_stance_mean_rad']:.2f}"
        print(f"{k:7d} | {e['survival_s']:10.2f} | {e['strides']:7d} | {ranges:>32} | "
              f"{e['yaw_rate_median_abs_rad_s'] or 0:16.2f} | {peak_text:>16} | {turns}")  # fmt: skip
    out = {"params": args.params, "controller": args.controller, "transition_velocity": args.transition_velocity or 0.1,
           "episodes": episodes, "seconds": args.seconds,
           "init_qpos_noise": config.env.init_qpos_noise, "rollout_wall_s": wall, "date": time.strftime("%Y-%m-%d"),
           "command": " ".join(["python benchmarks/yaw_diagnosis.py", *sys.argv[1:]])}  # fmt: skip
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_json(args.out, out)
    print(f"wrote {args.out.relative_to(ROOT) if args.out.is_relative_to(ROOT) else args.out}")


if __name__ == "__main__":
    main()

"""How much correction the planar reflex walker tolerates: survival under fixed residuals.

The gait-adjustment set-up (``configs/gait_adjust_planar.yaml``) adds a policy's corrections to
the reflex controller's excitations (``--space excitations``) or, with ``agent.residual_space:
reflex_params``, to its parameters at each step (``--space reflex_params``). This measures, without
any learning, how long the walker survives (10 s episodes, the preset's reset noise) when every
step adds
  - a constant offset +/- delta to one excitation (each of the 22 in turn) or parameter (each of
    the 37), or
  - white Gaussian noise of std sigma to all of them.
Prints a table and writes JSON.

    python benchmarks/reflex_sensitivity.py --json benchmarks/results/reflex_sensitivity.json
    python benchmarks/reflex_sensitivity.py --base-params runs/reflex_planar_robust/params_best.txt
    python benchmarks/reflex_sensitivity.py --space reflex_params --deltas 0.1 --sigmas 0 0.02 0.05 0.1 \
        --episodes 2 --json benchmarks/results/reflex_sensitivity_params.json
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from atsd3_jax.analysis.records import write_json

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=str(ROOT / "configs" / "gait_adjust_planar.yaml"))
    parser.add_argument("--deltas", type=float, nargs="+", default=[0.02, 0.05])
    parser.add_argument("--sigmas", type=float, nargs="+", default=[0.0, 0.005, 0.01, 0.02, 0.05])
    parser.add_argument("--episodes", type=int, default=4, help="episodes per setting (reset keys shared)")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--base-params", default=None, help="reflex parameters (default: the config's)")
    parser.add_argument("--space", choices=("excitations", "reflex_params"), default="excitations",
                        help="what the offsets and the noise are added to (agent.residual_space)")  # fmt: skip
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()

    from atsd3_jax.agents.reflex import PARAM_NAMES
    from atsd3_jax.agents.residual import policy_env
    from atsd3_jax.config import load_config
    from envs.l2m2019 import L2M_MUSCLE_LABELS
    from envs.wrappers import VmapWrapper

    overrides = {"agent.residual_scale": 1.0, "agent.residual_space": args.space}
    if args.base_params:
        overrides["agent.base_params"] = args.base_params
    config = load_config(args.config, overrides)
    env = policy_env(config)
    batched = VmapWrapper(env)
    steps = round(args.seconds / env.dt)
    if args.space == "excitations":
        labels = [f"{m}_{side}" for side in "rl" for m in L2M_MUSCLE_LABELS]
    else:
        labels = list(PARAM_NAMES[: env.action_size])
    size = len(labels)
    offsets, noise_std, names = [], [], []
    for delta in args.deltas:
        for k, label in enumerate(labels):
            for sign in (1.0, -1.0):
                offsets.append(np.eye(size)[k] * sign * delta)
                noise_std.append(0.0)
                names.append(("offset", label, sign * delta))
    for sigma in args.sigmas:
        offsets.append(np.zeros(size))
        noise_std.append(sigma)
        names.append(("noise", "all", sigma))
    settings = len(names)
    offset = jnp.asarray(np.repeat(np.stack(offsets), args.episodes, axis=0), jnp.float32)
    std = jnp.asarray(np.repeat(noise_std, args.episodes), jnp.float32)
    reset_keys = jnp.tile(jax.random.split(jax.random.PRNGKey(0), args.episodes), (settings, 1))

    @jax.jit
    def survival(key):
        state = batched.reset(reset_keys)

        def step(carry, t):
            state, alive = carry
            noise = std[:, None] * jax.random.normal(jax.random.fold_in(key, t), offset.shape)
            state = batched.step(state, offset + noise)
            fallen = jax.vmap(env.gait_record)(state)["fallen"]
            alive = alive & ~fallen & jnp.isfinite(state.reward)
            return (state, alive), alive

        _, alive = jax.lax.scan(step, (state, jnp.ones(len(std), bool)), jnp.arange(steps))
        return alive.sum(axis=0) * env.dt

    start = time.perf_counter()
    seconds = np.asarray(survival(jax.random.PRNGKey(1))).reshape(settings, args.episodes)
    wall = time.perf_counter() - start
    rows = [
        {"kind": kind, "muscle": muscle, "value": value, "survival_s_mean": float(s.mean()),
         "walked_10_s": int((s >= args.seconds - 1e-6).sum())}
        for (kind, muscle, value), s in zip(names, seconds, strict=True)
    ]  # fmt: skip
    print(f"{settings} settings x {args.episodes} episodes x {args.seconds:g} s in {wall:.1f} s")
    print(f"{'kind':8} {'target':8} {'value':>7} {'survival (s)':>13} {'walked':>7}")
    for r in rows:
        print(f"{r['kind']:8} {r['muscle']:8} {r['value']:+7.3f} {r['survival_s_mean']:13.2f} "
              f"{r['walked_10_s']:>4}/{args.episodes}")  # fmt: skip
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        record = {"config": str(Path(args.config).resolve().relative_to(ROOT)), "episodes": args.episodes,
                  "space": args.space,
                  "base_params": config.agent.base_params, "seconds": args.seconds, "wall_s": wall,
                  "rows": rows}  # fmt: skip
        write_json(args.json, record)


if __name__ == "__main__":
    main()

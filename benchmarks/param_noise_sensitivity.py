"""How far parameter noise moves an SD3-family actor: the action distance against sigma, and per leaf.

For each checkpoint of an AT_SD3 run (``--checkpoints``, default: all of them), on ``--states``
states of the checkpoint's policy pool (its replay states), it prints
- the action distance of a fresh perturbation (``param_noise.perturb``, every leaf outside the
  LayerNorms) at sigma 1e-2 ... 1e-6, as the learner measures it (``param_noise.action_distance``),
  the mean over ``--draws`` perturbations, and that distance per unit sigma;
- at ``--leaf-sigma`` (1e-4), the distance when one leaf alone is perturbed, for every leaf that
  parameter noise perturbs (the same mean);
- what the distance scales with: the RMS of the actor's input (with AT_SD3 the autoencoder's
  latent of the attention-reconstructed state), of each actor kernel, and of the actor's
  pre-tanh output (its saturation).
Writes ``--out`` (JSON). Issue 32 section 2's measurement:

    atsd3 train --config configs/at_sd3.yaml --run-dir runs/pn_pend env_name=pendulum \
        train.total_env_steps=48000 train.num_envs=8 agent.batch_size=64 agent.param_noise_interval=25 \
        train.replay_ratio=1.0 train.warmup_transitions=2000 train.buffer_capacity=48000 \
        train.steps_per_chunk=100 train.checkpoint_every_chunks=5 train.keep_checkpoints=100
    python benchmarks/param_noise_sensitivity.py runs/pn_pend --out benchmarks/results/param_noise_sensitivity.json
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from atsd3_jax.analysis.records import write_json
from atsd3_jax.training.runtime import enable_compilation_cache

SIGMAS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6)


def _leaf_names(params) -> list[str]:
    import jax

    return [jax.tree_util.keystr(path) for path, _ in jax.tree_util.tree_flatten_with_path(params)[0]]


def measure(policy, learner, states: int, leaf_sigma: float, draws: int = 8, seed: int = 0) -> dict:
    """The distances of one checkpoint's policy (see the module docstring); ``learner``: its run's
    (``sd3_checkpoint.acting_learner``), for the actor's inputs."""
    import jax
    import jax.numpy as jnp

    from atsd3_jax.agents.sd3 import param_noise

    obs = jnp.asarray(np.asarray(policy.pool.data.obs)[: min(states, int(policy.pool.size))], jnp.float32)
    key = jax.random.PRNGKey(seed)
    pairs = policy.sample_pairs(jax.random.fold_in(key, 1), obs.shape[0])
    state = policy.params

    def act(actor_params):
        return policy.apply(state.replace(actor_params=actor_params), obs, pairs)

    clean = act(state.actor_params)
    by_sigma = {}
    for k, sigma in enumerate(SIGMAS):
        keys = jax.random.split(jax.random.fold_in(key, 10 + k), draws)
        noisy = [param_noise.perturb(state.actor_params, d, jnp.float32(sigma)) for d in keys]
        by_sigma[f"{sigma:g}"] = float(np.mean([param_noise.action_distance(clean, act(n)) for n in noisy]))
    flat, treedef = jax.tree.flatten(state.actor_params)
    names = _leaf_names(state.actor_params)
    per_leaf = {}
    for i, name in enumerate(names):
        if "LayerNorm" in name:  # parameter noise leaves the LayerNorms alone
            continue
        distances = []
        for leaf_key in jax.random.split(jax.random.fold_in(key, 1000 + i), draws):
            one = [x + leaf_sigma * jax.random.normal(leaf_key, x.shape, x.dtype) if j == i else x
                   for j, x in enumerate(flat)]  # fmt: skip
            distances.append(param_noise.action_distance(clean, act(jax.tree.unflatten(treedef, one))))
        per_leaf[name] = float(np.mean(distances))
    _, actor_input = learner._both_features(state, obs, pairs)
    actor = learner.networks.actor
    unit = jnp.clip(2.0 * (clean - actor.low) / (actor.high - actor.low) - 1.0, -1 + 1e-6, 1 - 1e-6)
    kernels = {n: _rms(x) for n, x in zip(names, flat, strict=True) if n.endswith("['kernel']")}
    scales = {"actor_input_rms": _rms(actor_input), "pre_tanh_rms": _rms(jnp.arctanh(unit)), "kernel_rms": kernels}
    return {"distance_by_sigma": by_sigma, "distance_per_unit_sigma": by_sigma[f"{SIGMAS[-1]:g}"] / SIGMAS[-1],
            "leaf_sigma": leaf_sigma, "distance_per_leaf": per_leaf, **scales, "states": int(obs.shape[0]),
            "draws": draws}  # fmt: skip


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(np.asarray(x, np.float64)))))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--checkpoints", type=int, nargs="*", help="default: every checkpoint of the run")
    parser.add_argument("--states", type=int, default=256)
    parser.add_argument("--leaf-sigma", type=float, default=1e-4)
    parser.add_argument("--draws", type=int, default=8, help="perturbations averaged per figure")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    enable_compilation_cache()
    from atsd3_jax.agents.sd3 import checkpoint as sd3_checkpoint
    from atsd3_jax.training.checkpoint import Checkpoints
    from atsd3_jax.training.run_dir import RunDir

    run = RunDir.open(args.run_dir)
    config = run.read_config()
    if not (config.agent.param_noise and config.agent.attention):
        raise SystemExit(f"{args.run_dir}: needs an AT_SD3 run (agent.param_noise and agent.attention: its pool)")
    checkpoints = Checkpoints(run.checkpoint_dir, create=False)
    learner = sd3_checkpoint.acting_learner(config)
    results = {}
    t0 = time.perf_counter()
    try:
        for step in args.checkpoints or checkpoints.steps():
            policy = sd3_checkpoint.load_policy(config, checkpoints, step)
            results[str(step)] = measure(policy, learner, args.states, args.leaf_sigma, args.draws)
            r = results[str(step)]
            top = sorted(r["distance_per_leaf"].items(), key=lambda kv: -kv[1])[:3]
            print(f"checkpoint {step:5d} | " + " ".join(f"{s}: {d:.3g}" for s, d in r["distance_by_sigma"].items())
                  + f" | per unit sigma {r['distance_per_unit_sigma']:.3g} | input RMS {r['actor_input_rms']:.3g}"
                  + f" | pre-tanh RMS {r['pre_tanh_rms']:.3g} | top leaves "
                  + ", ".join(f"{n} {d:.2g}" for n, d in top))  # fmt: skip
    finally:
        checkpoints.close()
    out = {"run": str(args.run_dir), "checkpoints": results, "wall_s": time.perf_counter() - t0,
           "date": time.strftime("%Y-%m-%d")}  # fmt: skip
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        write_json(args.out, out)
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

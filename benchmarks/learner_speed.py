"""Learner and training-chunk speed: SD3 / TD3 / DDPG updates per second at Table 2 sizes, the
full training chunk's env steps per second, its compile time and the peak memory with a 5e6 buffer.

Updates (``--algorithms``: sd3 td3 ddpg, and AT_SD3's at_sd3 = attention over n = 10 pairs per
state + autoencoder, sd3_ae = autoencoder only): batch 256, K 50, obs 339, act 22, hidden
256-128-64, Adam; one SD3 update = both halves, each with its own minibatch from a filled
replay buffer (float16 obs). ``--updates`` updates run inside one compiled ``lax.scan``; each
figure is the median of ``--repeats`` timings (the best is also written). With ``--torch
PYTHON`` (an interpreter with torch, e.g. from the ``bench-torch`` extra), the PyTorch peer
(``torch_sd3_reference.py``, 2 threads) runs in the same session, alternating with the JAX
timings, and the ratio is reported.

The machine's bound: the matmul FLOPs of one update are counted from its jaxpr (2 m n k per
``dot_general``, times the length of each enclosing ``lax.scan``: XLA's cost analysis counts a
loop's body once, which halves SD3's two-half update and more); the same session times float32
``jnp.dot`` over the update's own dense-layer shapes (the critics on the batch and on the K-sample
target's batch x K rows, the actor on the batch), and each update's achieved matmul FLOP/s is
reported as a fraction of that measured throughput.

    python benchmarks/learner_speed.py --torch .venv/bin/python --json benchmarks/results/learner_speed.json
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--updates", type=int, default=20, help="updates per compiled scan")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--algorithms", nargs="+", default=["sd3", "td3", "ddpg"], help="sd3 td3 ddpg at_sd3 sd3_ae")
    parser.add_argument("--devices", type=int, default=1, help="XLA host devices to shard the minibatch over")
    parser.add_argument("--torch", default=None, help="a Python with torch: run the PyTorch SD3 peer too")
    parser.add_argument("--chunk", action="store_true", help="also time the l2m2019 training chunk")
    parser.add_argument("--chunk-overrides", nargs="*", default=[], help="config overrides for --chunk (key=value)")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()

    sys.path.insert(0, str(ROOT))
    from atsd3_jax.analysis.records import write_json
    from atsd3_jax.training.runtime import start_jax

    jax = start_jax(args.devices)
    results: dict = {
        "date": time.strftime("%Y-%m-%d"),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs",
        "jax": jax.__version__,
        "devices": len(jax.devices()),
        "updates_per_scan": args.updates,
        "repeats": args.repeats,
    }
    learners = {alg: _compiled_updates(alg, args.updates, args.devices) for alg in args.algorithms}
    bound = _matmul_bound()
    rows = []
    torch_rates = []
    rates = {alg: [] for alg in learners}
    bounds = []
    for _ in range(args.repeats):  # alternate the peer and ours so both see the same machine load
        if args.torch:
            torch_rates.append(_torch_rate(args.torch))
        for alg, (run, _) in learners.items():
            rates[alg].append(run())
        bounds.append(bound())
    results["matmul_bound_flop_per_s"] = _median(bounds)
    rows.append(("matmul bound GFLOP/s", _median(bounds) / 1e9, max(bounds) / 1e9))
    for alg, (_, flops) in learners.items():
        results[f"{alg}_updates_per_s"] = _median(rates[alg])
        results[f"{alg}_updates_per_s_best"] = max(rates[alg])
        results[f"{alg}_flops_per_update"] = flops
        results[f"{alg}_of_bound"] = flops * _median(rates[alg]) / _median(bounds)
        rows.append((f"{alg.upper()} updates/s", results[f"{alg}_updates_per_s"], max(rates[alg])))
    if torch_rates:
        results["torch_sd3_updates_per_s"] = _median(torch_rates)
        results["sd3_vs_torch"] = results["sd3_updates_per_s"] / results["torch_sd3_updates_per_s"]
        rows.append(("PyTorch SD3 updates/s", results["torch_sd3_updates_per_s"], max(torch_rates)))
    if args.chunk:
        results["chunk"] = _chunk(args.chunk_overrides)
    print(f"\n{'':28s} {'median':>10s} {'best':>10s}")
    for name, median, best in rows:
        print(f"{name:28s} {median:10.2f} {best:10.2f}")
    if "at_sd3" in rates and "sd3" in rates:
        results["at_sd3_vs_sd3"] = results["at_sd3_updates_per_s"] / results["sd3_updates_per_s"]
        print(f"AT_SD3 / SD3: {results['at_sd3_vs_sd3']:.2f}x (target >= 0.5x)")
    for alg in learners:
        print(f"{alg.upper()}: {results[f'{alg}_flops_per_update'] / 1e9:.3f} GFLOP of matmuls per update, "
              f"{results[f'{alg}_of_bound']:.0%} of the measured matmul bound (target >= 70 %)")  # fmt: skip
    if torch_rates:
        print(f"SD3 JAX / PyTorch: {results['sd3_vs_torch']:.2f}x (target >= 3x)")
    if args.chunk:
        c = results["chunk"]
        print(
            f"training chunk: {c['env_steps_per_s']:.0f} env steps/s ({c['updates_per_s']:.1f} updates/s), "
            f"compile {c['compile_s']:.1f} s, peak RSS {c['peak_rss_gib']:.2f} GiB "
            f"(buffer {c['buffer_gib']:.2f} GiB)"
        )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        write_json(args.json, results)
    return 0


VARIANTS = {
    "sd3": {"algorithm": "sd3"},
    "td3": {"algorithm": "td3"},
    "ddpg": {"algorithm": "ddpg"},
    "at_sd3": {"algorithm": "sd3", "attention": True, "attention_pairs": 10, "autoencoder": True},
    "sd3_ae": {"algorithm": "sd3", "autoencoder": True},
}


def _median(xs):
    xs = sorted(xs)
    return xs[len(xs) // 2]


def _compiled_updates(algorithm: str, n: int, devices: int):
    import jax
    import jax.numpy as jnp

    from atsd3_jax.agents.sd3 import replay_buffer as rb
    from atsd3_jax.agents.sd3.learner import make_learner
    from atsd3_jax.config import AgentConfig
    from atsd3_jax.training.sharding import make_mesh, replicated, split_axis

    agent = AgentConfig(**VARIANTS[algorithm])
    mesh = make_mesh(devices)
    learner = make_learner(339, 22, agent, 0.0, 1.0, mesh if mesh.size > 1 else None)
    size = 100_000
    keys = jax.random.split(jax.random.PRNGKey(0), 4)
    data = rb.Transition(
        jax.random.normal(keys[0], (size, 339)),
        jax.random.uniform(keys[1], (size, 22)),
        jax.random.normal(keys[2], (size,)),
        jnp.ones((size,)),
        jax.random.normal(keys[3], (size, 339)),
    )
    buffer = rb.add(rb.init(size, jax.tree.map(lambda x: x[0], data)), data)
    buffer = jax.device_put(buffer, jax.tree.map(lambda x: split_axis(mesh, 0, x.ndim), buffer))
    state = jax.device_put(learner.init(jax.random.PRNGKey(1)), replicated(mesh))

    @jax.jit
    def updates(state, key):
        return jax.lax.scan(lambda s, k: learner.update(s, buffer, k), state, jax.random.split(key, n))

    compiled = updates.lower(state, keys[0]).compile()
    flops = matmul_flops(jax.make_jaxpr(learner.update)(state, buffer, keys[0]).jaxpr)
    holder = {"state": state, "key": keys[0]}
    jax.block_until_ready(compiled(state, keys[0]))

    def run() -> float:
        holder["key"] = jax.random.fold_in(holder["key"], 1)
        start = time.perf_counter()
        out, _ = compiled(holder["state"], holder["key"])
        jax.block_until_ready(out)
        holder["state"] = out
        return n / (time.perf_counter() - start)

    return run, flops


def matmul_flops(jaxpr) -> float:
    """The FLOPs of a jaxpr's matrix products: 2 x the output's size x the contracted size per
    ``dot_general``, times each enclosing ``scan``'s length (a ``cond``: its costliest branch; a
    ``while``: its body once)."""
    total = 0.0
    for eqn in jaxpr.eqns:
        name = eqn.primitive.name
        if name == "dot_general":
            (contracted, _), _ = eqn.params["dimension_numbers"]
            lhs = eqn.invars[0].aval.shape
            total += 2.0 * math.prod(eqn.outvars[0].aval.shape) * math.prod(lhs[d] for d in contracted)
        elif name == "scan":
            total += eqn.params["length"] * matmul_flops(eqn.params["jaxpr"].jaxpr)
        elif name == "cond":
            total += max(matmul_flops(branch.jaxpr) for branch in eqn.params["branches"])
        elif name == "while":
            total += matmul_flops(eqn.params["body_jaxpr"].jaxpr)
        else:  # pjit, custom_jvp / custom_vjp, remat: their inner jaxpr
            for key in ("jaxpr", "call_jaxpr", "fun_jaxpr"):
                if key in eqn.params:
                    total += matmul_flops(getattr(eqn.params[key], "jaxpr", eqn.params[key]))
    return total


def _matmul_bound(repeats: int = 20):
    """A timer of float32 ``jnp.dot`` over one SD3 update's dense-layer shapes at Table 2's sizes
    (batch B 256, K 50, obs 339, act 22, hidden 256-128-64), forward only: each of the two critics
    on the batch (obs and action), the target critics' first layer on s' once and their action part
    and deeper layers on the B x K sampled actions (as ``critics_many_actions`` splits them), and
    the actor on the batch. Returns ``() -> FLOP/s``."""
    import jax
    import jax.numpy as jnp

    from atsd3_jax.config import AgentConfig

    agent = AgentConfig()
    b, bk, obs, act = agent.batch_size, agent.batch_size * agent.num_noise_samples, 339, 22
    critic, actor = [*agent.critic_hidden, 1], [obs, *agent.actor_hidden, act]
    deeper = list(itertools.pairwise(critic))
    per_critic = [(b, obs + act, critic[0]), *[(b, i, o) for i, o in deeper]]  # Q(s, a) on the batch
    per_critic += [(b, obs, critic[0]), (bk, act, critic[0]), *[(bk, i, o) for i, o in deeper]]  # the target
    shapes = 2 * per_critic + [(b, i, o) for i, o in itertools.pairwise(actor)]
    keys = jax.random.split(jax.random.PRNGKey(2), 2 * len(shapes))
    xs = [jax.random.normal(k, (m, a)) for k, (m, a, _) in zip(keys[::2], shapes, strict=True)]
    ws = [jax.random.normal(k, (a, b)) / a for k, (_, a, b) in zip(keys[1::2], shapes, strict=True)]
    flops = repeats * sum(2 * m * a * b for m, a, b in shapes)

    @jax.jit
    def dots(xs, ws):
        def body(total, _):  # each product depends on the carry, so none is hoisted out of the loop
            return total + sum(jnp.sum(jnp.dot(x + total, w)) for x, w in zip(xs, ws, strict=True)) * 1e-9, None

        return jax.lax.scan(body, jnp.zeros(()), None, length=repeats)[0]

    jax.block_until_ready(dots(xs, ws))

    def run() -> float:
        start = time.perf_counter()
        jax.block_until_ready(dots(xs, ws))
        return flops / (time.perf_counter() - start)

    return run


def _torch_rate(python: str) -> float:
    out = subprocess.run(
        [python, str(ROOT / "benchmarks" / "torch_sd3_reference.py"), "--updates", "15", "--repeats", "1"],
        capture_output=True,
        text=True,
        check=True,
    )
    return float(json.loads(out.stdout.strip().splitlines()[-1])["sd3_updates_per_s"])


def _chunk(overrides: list[str]) -> dict:
    """Two chunks of the leg env with a 5e6 buffer: compile time, then the second chunk's speed."""
    import jax
    import yaml

    from atsd3_jax.agents.sd3.train import Trainer
    from atsd3_jax.config import make_config

    values = {"train.num_envs": 32, "train.steps_per_chunk": 50, "train.replay_ratio": 1 / 32,
              "train.warmup_transitions": 0}  # fmt: skip
    values.update({k: yaml.safe_load(v) for k, v in (o.split("=", 1) for o in overrides)})
    config = make_config(values)
    trainer = Trainer(config)
    state = trainer.init()
    state, _ = trainer.chunk(state, 0)
    jax.block_until_ready(state)
    start = time.perf_counter()
    state, metrics = trainer.chunk(state, config.train.transitions_per_chunk)
    jax.block_until_ready(state)
    seconds = time.perf_counter() - start
    steps = config.train.transitions_per_chunk * config.train.num_seeds
    return {
        "overrides": values,
        "compile_s": trainer.compile_s,
        "env_steps_per_s": steps / seconds,
        "updates_per_s": float(jax.device_get(metrics["updates"]).mean()) / seconds,
        "buffer_gib": trainer.buffer_bytes() / 2**30,
        "peak_rss_gib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20,
    }


if __name__ == "__main__":
    raise SystemExit(main())

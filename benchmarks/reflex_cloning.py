"""Can AT_SD3's networks clone the reflex walker? Behaviour cloning, then closed-loop walks.

Collects the reflex walker's closed loop (``agent.base_params`` of the config, with
``train.warmup_noise`` on its excitations, as ``train.warmup_actions: reflex`` fills the replay
buffer), fits each network below to its excitations by behaviour cloning on normalised
observations (Adam, minibatches of 256, the mean squared error), and lets each clone walk from
fresh resets in place of the reflex controller. The observations are normalised by the collected
data's own mean and std (floor 1e-3), fixed, not by the trainer's running statistics. The networks are the project's own
(``atsd3_jax.agents.sd3.networks``): the actor of Table 2 (256-128-64, layer norm) on s, or on the latent of
an autoencoder's encoder trained through the cloning loss, and the same with s replaced by
s + the mean of 10 random buffer states (AT_SD3's attention reconstruction with uniform weights).

    python benchmarks/reflex_cloning.py --json benchmarks/results/reflex_cloning.json
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from atsd3_jax.agents.residual import training_env  # noqa: E402
from atsd3_jax.agents.sd3.networks import MLP, Actor  # noqa: E402
from atsd3_jax.analysis.records import write_json  # noqa: E402
from atsd3_jax.config import load_config  # noqa: E402
from envs.wrappers import wrap_for_training  # noqa: E402

# (name, encoder hidden widths, latent size or 0 for no encoder, attention-like mixing)
NETWORKS = (
    ("actor on s", (), 0, False),
    ("Table 2 encoder 256-128-64-32-16 -> 3, actor", (256, 128, 64, 32, 16), 3, False),
    ("encoder 256-128-64-32-16 -> 32, actor", (256, 128, 64, 32, 16), 32, False),
    ("encoder 256-128 -> 64, actor (paper_mode_planar)", (256, 128), 64, False),
    ("actor on s + mean of 10 buffer states", (), 0, True),
    ("encoder 256-128 -> 64 on s + mean of 10 buffer states", (256, 128), 64, True),
)
ATTENTION_PAIRS = 10


def collect(env, num_envs: int, steps: int, noise: float, key: jax.Array) -> tuple[np.ndarray, np.ndarray]:
    """The reflex walker's closed loop with white noise on its excitations: (obs, reflex action)."""

    @jax.jit
    def chunk(state, key):
        def step(state, k):
            reflex = state.info["reflex_action"]
            action = jnp.clip(reflex + noise * jax.random.normal(k, reflex.shape), 0.0, 1.0)
            return env.step(state, action), (state.obs, reflex)

        return jax.lax.scan(step, state, jax.random.split(key, 100))

    key, k_reset = jax.random.split(key)
    state = env.reset(jax.random.split(k_reset, num_envs))
    obs, actions = [], []
    for _ in range(steps // 100):
        key, k = jax.random.split(key)
        state, (o, a) = chunk(state, k)
        obs.append(np.asarray(o).reshape(-1, o.shape[-1]))
        actions.append(np.asarray(a).reshape(-1, a.shape[-1]))
    return np.concatenate(obs), np.concatenate(actions)


class Clone:
    """An (encoder ->) actor on normalised observations, optionally with the attention-like mix."""

    def __init__(self, encoder_hidden, latent: int, mix: bool, obs: np.ndarray, action_size: int):
        self.encoder = MLP(tuple(encoder_hidden), latent) if latent else None
        self.actor = Actor(action_size, layer_norm=True)
        self.mix = mix
        self.mean, self.std = obs.mean(0), obs.std(0) + 1e-3
        self.data = jnp.asarray(self.normalize(obs))

    def normalize(self, obs):
        return jnp.clip((obs - self.mean) / self.std, -10.0, 10.0)

    def init(self, key):
        k_enc, k_act = jax.random.split(key)
        x = self.data[:1]
        enc = self.encoder.init(k_enc, x) if self.encoder else {}
        features = self.encoder.apply(enc, x) if self.encoder else x
        return {"encoder": enc, "actor": self.actor.init(k_act, features)}

    def apply(self, params, normalized, key):
        if self.mix:  # s + the mean of ATTENTION_PAIRS random buffer states, one draw for the batch
            pairs = jax.random.randint(key, (ATTENTION_PAIRS,), 0, self.data.shape[0])
            normalized = normalized + jnp.mean(self.data[pairs], axis=0)
        features = self.encoder.apply(params["encoder"], normalized) if self.encoder else normalized
        return self.actor.apply(params["actor"], features)


def fit(clone: Clone, actions: np.ndarray, updates: int, key: jax.Array):
    """Behaviour cloning: Adam 1e-3 on the mean squared excitation error; returns params, RMSE."""
    optimizer = optax.adam(1e-3)
    targets = jnp.asarray(actions)
    params = clone.init(key)

    @jax.jit
    def run(params, opt_state, key):
        def one(carry, k):
            params, opt_state = carry
            k_batch, k_mix = jax.random.split(k)
            idx = jax.random.randint(k_batch, (256,), 0, targets.shape[0])

            def loss_of(p):
                return jnp.mean((clone.apply(p, clone.data[idx], k_mix) - targets[idx]) ** 2)

            loss, grads = jax.value_and_grad(loss_of)(params)
            updates_, opt_state = optimizer.update(grads, opt_state)
            return (optax.apply_updates(params, updates_), opt_state), loss

        (params, opt_state), losses = jax.lax.scan(one, (params, opt_state), jax.random.split(key, 1000))
        return params, opt_state, jnp.mean(losses[-100:])

    opt_state = optimizer.init(params)
    for _ in range(updates // 1000):
        key, k = jax.random.split(key)
        params, opt_state, loss = run(params, opt_state, k)
    return params, float(jnp.sqrt(loss))


def walk(env, clone: Clone, params, num_envs: int, steps: int, dt: float, key: jax.Array) -> dict:
    """Closed-loop episodes of the clone from fresh resets: survival and forward travel."""

    @jax.jit
    def rollout(key):
        state = env.reset(jax.random.split(key, num_envs))
        x0 = state.data.qpos[:, 0]

        def step(carry, k):
            state, alive, length, x = carry
            nxt = env.step(state, clone.apply(params, clone.normalize(state.obs), k))
            alive = alive & (nxt.done == 0)  # a done step's state is already the next reset's
            x = jnp.where(alive, nxt.data.qpos[:, 0], x)
            return (nxt, alive, length + alive, x), None

        init = (state, jnp.ones(num_envs, bool), jnp.zeros(num_envs), x0)
        (_, _, length, x), _ = jax.lax.scan(step, init, jax.random.split(key, steps))
        return length, x - x0

    length, distance = (np.asarray(v) for v in rollout(key))
    survival = (length + 1) * dt  # the last step (truncation at the episode limit) ends every episode
    return {
        "walked_full": int(np.sum(length >= steps - 1)),
        "episodes": num_envs,
        "survival_s_mean": float(np.mean(survival)),
        "survival_s_min": float(np.min(survival)),
        "speed_m_s": float(np.sum(distance) / np.sum(survival)),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default=str(ROOT / "configs" / "paper_mode_planar.yaml"))
    parser.add_argument("--envs", type=int, default=32, help="envs collecting and walking")
    parser.add_argument("--steps", type=int, default=1000, help="control steps collected per env (1000: 10 s)")
    parser.add_argument("--updates", type=int, default=20_000, help="cloning updates per network")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)

    config = load_config(args.config, {"train.num_envs": args.envs})
    env = wrap_for_training(training_env(config))
    dt, steps = config.env.ctrl_dt, config.env.episode_steps
    start = time.perf_counter()
    obs, actions = collect(env, args.envs, args.steps, config.train.warmup_noise, jax.random.PRNGKey(0))
    print(f"collected {obs.shape[0]:,} reflex transitions (noise {config.train.warmup_noise}) "
          f"in {time.perf_counter() - start:.1f} s")  # fmt: skip
    rows = []
    print("| network | cloning RMSE | walked 10 s | survival (s), mean / min | speed (m/s) |")
    print("|---|---:|---:|---|---:|")
    for name, hidden, latent, mix in NETWORKS:
        clone = Clone(hidden, latent, mix, obs, actions.shape[-1])
        params, rmse = fit(clone, actions, args.updates, jax.random.PRNGKey(1))
        walked = walk(env, clone, params, args.envs, steps, dt, jax.random.PRNGKey(7))
        result = {"network": name, "cloning_rmse": rmse, **walked}
        rows.append(result)
        print(f"| {name} | {rmse:.4f} | {result['walked_full']} / {args.envs} | "
              f"{result['survival_s_mean']:.2f} / {result['survival_s_min']:.2f} | {result['speed_m_s']:.2f} |",
              flush=True)  # fmt: skip
    wall = time.perf_counter() - start
    print(f"wall time {wall:.0f} s")
    if args.json:
        record = {
            "config": str(Path(args.config).resolve().relative_to(ROOT)), "transitions": int(obs.shape[0]),
            "updates": args.updates, "warmup_noise": config.train.warmup_noise, "wall_s": wall, "rows": rows,
        }  # fmt: skip
        write_json(args.json, record)
    return 0


if __name__ == "__main__":
    sys.exit(main())

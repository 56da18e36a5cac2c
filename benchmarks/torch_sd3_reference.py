"""A plain PyTorch SD3 update (Pan et al. 2020's code structure) at Table 2 sizes: the peer for
``learner_speed.py``. Two actors, two critics and their targets, Adam 1e-4, batch 256, K = 50
noisy next actions per next state (next states repeated K times, as in SD3's code), obs 339,
act 22, hidden 256-128-64; one update = both halves, each with its own batch.

    python benchmarks/torch_sd3_reference.py --threads 2 --updates 30   # prints JSON

Needs the ``bench-torch`` extra (``pip install -e ".[bench-torch]"``).
"""

from __future__ import annotations

import argparse
import copy
import json
import time

import torch
from torch import nn

OBS, ACT, HIDDEN, BATCH, K = 339, 22, (256, 128, 64), 256, 50
GAMMA, TAU, NOISE, CLIP, BETA = 0.99, 0.005, 0.2, 0.5, 0.05


def mlp(inp: int, out: int) -> nn.Sequential:
    layers, width = [], inp
    for h in HIDDEN:
        layers += [nn.Linear(width, h), nn.ReLU()]
        width = h
    return nn.Sequential(*layers, nn.Linear(width, out))


class Actor(nn.Module):
    def __init__(self):
        super().__init__()
        self.net = mlp(OBS, ACT)

    def forward(self, s):
        return 0.5 * (torch.tanh(self.net(s)) + 1.0)  # excitations in [0, 1]


class Critic(nn.Module):
    def __init__(self):
        super().__init__()
        self.net = mlp(OBS + ACT, 1)

    def forward(self, s, a):
        return self.net(torch.cat([s, a], -1))


class SD3:
    def __init__(self):
        self.actors = [Actor(), Actor()]
        self.critics = [Critic(), Critic()]
        self.actor_targets = [copy.deepcopy(a) for a in self.actors]
        self.critic_targets = [copy.deepcopy(c) for c in self.critics]
        self.actor_opts = [torch.optim.Adam(a.parameters(), lr=1e-4) for a in self.actors]
        self.critic_opts = [torch.optim.Adam(c.parameters(), lr=1e-4) for c in self.critics]

    def softmax_target(self, actor_target, next_state):
        with torch.no_grad():
            a = actor_target(next_state)  # [B, A]
            a = a.unsqueeze(1).repeat(1, K, 1)  # [B, K, A]
            noise = (torch.randn_like(a) * NOISE).clamp(-CLIP, CLIP)
            a = (a + noise).clamp(0.0, 1.0).reshape(-1, ACT)
            s = next_state.unsqueeze(1).repeat(1, K, 1).reshape(-1, OBS)
            q = torch.min(self.critic_targets[0](s, a), self.critic_targets[1](s, a)).view(-1, K)
            w = torch.softmax(BETA * q, dim=1)
            return (w * q).sum(1, keepdim=True)

    def half(self, i, batch):
        s, a, s2, r, not_done = batch
        with torch.no_grad():
            y = r + GAMMA * not_done * self.softmax_target(self.actor_targets[i], s2)
        loss = nn.functional.mse_loss(self.critics[i](s, a), y)
        self.critic_opts[i].zero_grad()
        loss.backward()
        self.critic_opts[i].step()
        actor_loss = -self.critics[i](s, self.actors[i](s)).mean()
        self.actor_opts[i].zero_grad()
        actor_loss.backward()
        self.actor_opts[i].step()
        with torch.no_grad():
            for net, tgt in ((self.actors[i], self.actor_targets[i]), (self.critics[i], self.critic_targets[i])):
                for p, tp in zip(net.parameters(), tgt.parameters(), strict=True):
                    tp.mul_(1 - TAU).add_(TAU * p)


def sample(n: int):
    return (torch.randn(n, OBS), torch.rand(n, ACT), torch.randn(n, OBS), torch.randn(n, 1), torch.ones(n, 1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--updates", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    agent = SD3()
    buffer = sample(100_000)

    def batch():
        idx = torch.randint(0, 100_000, (BATCH,))
        return tuple(x[idx] for x in buffer)

    for _ in range(3):  # warm up
        agent.half(0, batch())
        agent.half(1, batch())
    rates = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        for _ in range(args.updates):
            agent.half(0, batch())
            agent.half(1, batch())
        rates.append(args.updates / (time.perf_counter() - start))
    rates.sort()
    print(
        json.dumps(
            {"torch_version": torch.__version__, "threads": args.threads, "sd3_updates_per_s": rates[len(rates) // 2]}
        )
    )


if __name__ == "__main__":
    main()

"""The cost of a gradient step of ``reqiba train`` against the least PyTorch can do for it (prints JSON).

For each preset (``fast``: batch 256; ``paper``: batch 2048), torch on one thread:

- ``ours``: ``model.train(1, batch_size)`` of :func:`reqiba_sb3.training.make_model`'s model after its
  replay buffer was filled past ``learning_starts`` (sampling, the cached target Q-values, Double-DQN
  targets, the Huber loss, backward, clipping, foreach Adam: everything a gradient step of training does);
- ``floor``: the same arithmetic written as plainly as PyTorch allows, on tensors already in memory:
  a dueling network of the same widths built from ``nn.Linear`` (32 -> 128 -> {64 -> 1, 64 -> 10}),
  the online network on the next observations (no gradient, for the Double-DQN argmax), the target
  Q-values given (as the cache gives most of them), the online network on the observations, the
  Huber loss, backward, gradient clipping, foreach Adam. No sampling, no dict observations, no
  features extractor, no bookkeeping.

``ours / floor`` near 1 says the gradient step is arithmetic: no bookkeeping change makes it faster,
only less arithmetic (smaller batches, fewer steps), which changes what is learned. Medians over
``--rounds`` alternating timings of ``--steps`` steps each.

    python bench/gradient_floor.py [--presets fast paper] [--steps 200] [--rounds 5]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from collections.abc import Callable

import torch as th
from torch import nn
from torch.nn import functional as F

from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.training.presets import preset
from reqiba_sb3.training.train import make_model


class PlainDueling(nn.Module):
    """The default REQIBA head as plain layers (features 32 -> shared 128 -> streams 64 -> V, A)."""

    def __init__(self, features: int = 32, shared: int = 128, stream: int = 64, actions: int = 10) -> None:
        super().__init__()
        self.shared = nn.Linear(features, shared)
        self.v1, self.v2 = nn.Linear(shared, stream), nn.Linear(stream, 1)
        self.a1, self.a2 = nn.Linear(shared, stream), nn.Linear(stream, actions)

    def forward(self, x: th.Tensor) -> th.Tensor:
        h = F.relu(self.shared(x))
        v = self.v2(F.relu(self.v1(h)))
        a = self.a2(F.relu(self.a1(h)))
        return v + a - a.mean(dim=1, keepdim=True)


def floor_step(batch: int, seed: int = 0) -> Callable[[], None]:
    """One plain Double-DQN gradient step on fixed tensors (see the module docstring)."""
    gen = th.Generator().manual_seed(seed)
    net = PlainDueling()
    opt = th.optim.Adam(net.parameters(), lr=1e-3, foreach=True)
    params = list(net.parameters())
    obs, next_obs = th.randn(batch, 32, generator=gen), th.randn(batch, 32, generator=gen)
    actions = th.randint(0, 10, (batch, 1), generator=gen)
    rewards, target_q = th.randn(batch, 1, generator=gen), th.randn(batch, 10, generator=gen)

    def step() -> None:
        with th.no_grad():
            best = net(next_obs).argmax(dim=1, keepdim=True)
            y = rewards + 0.9 * target_q.gather(1, best)
        loss = F.smooth_l1_loss(net(obs).gather(1, actions), y)
        opt.zero_grad()
        loss.backward()
        th.nn.utils.clip_grad_norm_(params, 10.0)
        opt.step()

    return step


def ours_step(preset_name: str) -> tuple[Callable[[], None], int]:
    """``model.train(1, batch_size)`` of a model whose buffer holds ``learning_starts`` + 500 transitions."""
    _, kwargs = preset(preset_name)
    model = make_model(ReqibaConfig(), preset_name=preset_name, seed=0, overrides={"learning_starts": 10**9})
    model.learn(int(kwargs["learning_starts"]) + 500)  # fill the buffer only (learning starts never)
    batch = int(kwargs["batch_size"])
    model.policy.set_training_mode(True)
    return lambda: model.train(1, batch), batch


def ms_per_step(step: Callable[[], None], steps: int) -> float:
    step()
    start = time.perf_counter()
    for _ in range(steps):
        step()
    return (time.perf_counter() - start) / steps * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presets", nargs="+", default=["fast", "paper"])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    th.set_num_threads(1)
    results = []
    for name in args.presets:
        ours, batch = ours_step(name)
        floor = floor_step(batch)
        timings: dict[str, list[float]] = {"ours": [], "floor": []}
        for r in range(args.rounds):
            order = (("ours", ours), ("floor", floor)) if r % 2 == 0 else (("floor", floor), ("ours", ours))
            for key, step in order:
                timings[key].append(ms_per_step(step, args.steps))
        ratios = [o / f for o, f in zip(timings["ours"], timings["floor"], strict=True)]
        results.append(
            {
                "preset": name,
                "batch_size": batch,
                "ms_per_gradient_step_median": {k: round(statistics.median(v), 3) for k, v in timings.items()},
                "ratio_ours_over_floor_median": round(statistics.median(ratios), 3),
                "runs": {k: [round(x, 3) for x in v] for k, v in timings.items()},
            }
        )
    out = {
        "benchmark": "gradient_floor",
        "steps_per_timing": args.steps,
        "rounds": args.rounds,
        "torch_threads": th.get_num_threads(),
        "load_average_1min": round(os.getloadavg()[0], 2),
        "results": results,
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()

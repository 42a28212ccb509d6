"""Hyperparameter presets of :class:`reqiba_sb3.DoubleDQN` for ``Reqiba-v0``.

``paper`` is Table II and Algorithm 1 of the paper; the zoo file ``zoo_configs/double_dqn.yml``
holds the same values (a test checks it). Episode counts assume one env.
"""

from __future__ import annotations

from typing import Any

#: preset name -> (episodes, DoubleDQN keyword arguments)
PRESETS: dict[str, tuple[int, dict[str, Any]]] = {
    # Table II / Algorithm 1: discount 0.1, replay 10 000, batch 2048, training as soon as the
    # replay holds one batch, one gradient step per env step, epsilon 1 -> 0.001 decayed x0.995
    # per episode, target net updated every 5 episodes, 2000 episodes. The learning rate is not
    # given in the paper: Keras' Adam default (1e-3).
    "paper": (
        2000,
        {
            "learning_rate": 1e-3,
            "gamma": 0.1,
            "buffer_size": 10_000,
            "batch_size": 2048,
            "learning_starts": 2048,
            "train_freq": 1,
            "gradient_steps": 1,
            "target_update_episodes": 5,
            "exploration_schedule": "exponential",
            "exploration_initial_eps": 1.0,
            "exploration_final_eps": 0.001,
            "exploration_decay": 0.995,
        },
    ),
    # Same algorithm, ~16x less compute per episode and 4x fewer episodes: smaller batches,
    # a gradient step every 4 env steps, faster epsilon decay.
    "fast": (
        500,
        {
            "learning_rate": 1e-3,
            "gamma": 0.1,
            "buffer_size": 10_000,
            "batch_size": 256,
            "learning_starts": 1000,
            "train_freq": 4,
            "gradient_steps": 1,
            "target_update_episodes": 5,
            "exploration_schedule": "exponential",
            "exploration_initial_eps": 1.0,
            "exploration_final_eps": 0.001,
            "exploration_decay": 0.98,
        },
    ),
}


def preset(name: str) -> tuple[int, dict[str, Any]]:
    """(episodes, DoubleDQN kwargs) of a preset (a copy)."""
    if name not in PRESETS:
        raise ValueError(f"preset={name!r} is unknown: allowed {sorted(PRESETS)}")
    episodes, kwargs = PRESETS[name]
    return episodes, dict(kwargs)

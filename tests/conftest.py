"""Shared pytest configuration and fixtures.

- ``--runslow`` enables tests marked ``slow``; ``-m "not integration"`` skips the long end-to-end
  tests (training runs, sweeps, subprocess kills), which run by default.
- ``kill_while_writing``: a process killed (SIGKILL) while it writes a file through
  ``reqiba_sb3.common.files.atomic_path`` (the crash-safety tests).
- The small-training fixtures used by the policy, replay-buffer and callback tests: ``small_env_kwargs``,
  ``make_small_env``, ``small_dqn_kwargs``, ``tiny_dqn`` and ``untrained_dqn``. Their numbers are this
  project's test choices (small enough to train in seconds), not the paper's.

Each module's own scenarios (a hand-built world, a sweep's base config tied to the command lines and group
names its tests spell out) stay in that module.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

if TYPE_CHECKING:
    import gymnasium as gym
    from stable_baselines3 import DQN

    from reqiba_sb3 import DoubleDQN

# Keep torch and NumPy from oversubscribing the 2 CI cores when pytest runs one process.
os.environ.setdefault("OMP_NUM_THREADS", "2")


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--runslow", action="store_true", default=False, help="run tests marked slow")
    parser.addoption(
        "--docs-as-written",
        action="store_true",
        default=False,
        help="run every code block of the docs as the page shows it and compare every output (hours)",
    )


def pytest_configure(config: pytest.Config) -> None:
    # The reader fuzz (tests/test_fuzz_readers.py): a few examples per reader by default, many with --runslow.
    if config.getoption("--runslow"):
        os.environ.setdefault("REQIBA_FUZZ_EXAMPLES", "300")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if config.getoption("--runslow"):
        return
    skip = pytest.mark.skip(reason="slow: run with --runslow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


# ------------------------------------------------------------------------------ crash safety
#: A process that writes ``argv[2]`` into a temporary of ``argv[1]`` (``atomic_path``) and kills itself
#: with SIGKILL before the temporary is renamed into place.
KILLED_WRITER = """
import os, signal, sys
from reqiba_sb3.common.files import atomic_path
with atomic_path(sys.argv[1]) as tmp:
    tmp.write_text(sys.argv[2])
    os.kill(os.getpid(), signal.SIGKILL)
"""


@pytest.fixture
def kill_while_writing() -> Callable[[Path, str], None]:
    """``kill(path, text)``: run :data:`KILLED_WRITER` on ``path`` and check that it died of SIGKILL,
    leaving its temporary (``.<name>.<pid>-...``) next to ``path`` and ``path`` itself untouched."""

    def kill(path: Path, text: str) -> None:
        out = subprocess.run([sys.executable, "-c", KILLED_WRITER, str(path), text], capture_output=True, check=False)
        assert out.returncode == -signal.SIGKILL, out.stderr

    return kill


# ------------------------------------------------------------------------------ small training setups
@pytest.fixture
def small_env_kwargs() -> dict[str, Any]:
    """Keyword arguments of a short Reqiba-v0 episode: ``episode_steps=20`` decisions (20 s at the default
    ``step_s=1`` s), every other field at its default. A fresh dict per test: a test may change its copy."""
    return {"episode_steps": 20}


@pytest.fixture
def make_small_env(small_env_kwargs: dict[str, Any]) -> Callable[[], gym.Env]:
    """A factory of fresh ``gym.make("Reqiba-v0", **small_env_kwargs)`` envs (20-decision episodes).

    Each call builds a new env; nothing is built before the test calls it, so the order in which a test
    draws random numbers is the test's own.
    """
    import gymnasium as gym

    import reqiba_sb3  # noqa: F401  (registers Reqiba-v0)

    def make() -> gym.Env:
        return gym.make("Reqiba-v0", **small_env_kwargs)

    return make


@pytest.fixture
def small_dqn_kwargs() -> dict[str, int]:
    """``DoubleDQN`` / SB3 ``DQN`` keyword arguments that train within a few ``make_small_env`` episodes.

    ``learning_starts=40`` env steps (two 20-step episodes), ``batch_size=32`` transitions,
    ``buffer_size=2000`` transitions, one gradient step (``gradient_steps=1``) every env step
    (``train_freq=1``). A fresh dict per test: a test may override an entry, e.g.
    ``{**small_dqn_kwargs, "learning_starts": 1000}``.
    """
    return {"learning_starts": 40, "batch_size": 32, "buffer_size": 2000, "train_freq": 1, "gradient_steps": 1}


@pytest.fixture
def tiny_dqn() -> Callable[..., DQN]:
    """A factory of stock SB3 ``DQN`` models with ``MultiInputPolicy`` for the callback tests.

    Fixed: ``learning_starts=10`` env steps, ``buffer_size=400`` transitions, ``batch_size=16`` transitions,
    ``target_update_interval=20`` env steps, one hidden layer of 32 units (``net_arch=[32]``), ``verbose=0``.

    ``make(env, tensorboard_log=None, *, train_freq=4, learning_rate=1e-4, seed=0)``:

    :param env: the env or VecEnv to train on.
    :param tensorboard_log: TensorBoard log folder, or None for no TensorBoard output.
    :param train_freq: env steps between gradient updates.
    :param learning_rate: Adam step size (1e-4 is SB3 DQN's default).
    :param seed: seed of the model's random number generators.
    """
    from stable_baselines3 import DQN

    def make(
        env: Any, tensorboard_log: str | None = None, *, train_freq: int = 4, learning_rate: float = 1e-4, seed: int = 0
    ) -> DQN:
        return DQN(
            "MultiInputPolicy",
            env,
            learning_starts=10,
            buffer_size=400,
            batch_size=16,
            train_freq=train_freq,
            learning_rate=learning_rate,
            target_update_interval=20,
            policy_kwargs={"net_arch": [32]},
            tensorboard_log=tensorboard_log,
            seed=seed,
            verbose=0,
        )

    return make


@pytest.fixture
def untrained_dqn() -> Callable[[gym.Env], DoubleDQN]:
    """A factory of ``DoubleDQN`` models with SB3's ``MultiInputPolicy`` that never train, to save with
    plain ``model.save`` (a file that stores no scenario) and load again.

    Fixed: ``learning_starts=10**6`` env steps (no update ever happens), ``buffer_size=64`` transitions,
    one hidden layer of 16 units (``net_arch=[16]``), ``seed=0``.

    ``make(env)``:

    :param env: the env whose spaces the model is built for.
    """
    from reqiba_sb3 import DoubleDQN

    def make(env: gym.Env) -> DoubleDQN:
        return DoubleDQN(
            "MultiInputPolicy", env, learning_starts=10**6, buffer_size=64, seed=0, policy_kwargs={"net_arch": [16]}
        )

    return make

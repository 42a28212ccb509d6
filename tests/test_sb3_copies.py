"""The parts of Stable-Baselines3 that reqiba_sb3 repeats or relies on line by line are the installed ones.

Each entry names an SB3 function, the stored copy of its source that our code was written against
(``tests/sb3_sections/<name>.py.txt``) and what in reqiba_sb3 repeats it. When SB3 changes one, this
test fails and says what to check; after checking (and adapting our code), store the new source:
``python -c "import inspect, ...; print(inspect.getsource(...))" > tests/sb3_sections/<name>.py.txt``.
"""

from __future__ import annotations

import inspect
import textwrap
from collections.abc import Callable
from pathlib import Path

import pytest
from stable_baselines3.common.buffers import DictReplayBuffer
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BaseModel, BasePolicy
from stable_baselines3.common.vec_env import DummyVecEnv
from stable_baselines3.dqn.dqn import DQN
from stable_baselines3.dqn.policies import DQNPolicy

SECTIONS = Path(__file__).parent / "sb3_sections"

#: SB3 function -> (its source when our code was written, what repeats or relies on it)
WATCHED: dict[str, tuple[Callable[..., object], str]] = {
    "OffPolicyAlgorithm._setup_model": (
        OffPolicyAlgorithm._setup_model,
        "DoubleDQN._setup_model (the placeholder that makes SB3 skip its replay buffer) and "
        "DoubleDQN._make_replay_buffer (builds the buffer as this section does, after the policy)",
    ),
    "OffPolicyAlgorithm._store_transition": (
        OffPolicyAlgorithm._store_transition,
        "DoubleDQN._store_transition (repeats it for reduced Dict observations, without its deepcopy)",
    ),
    "DictReplayBuffer._get_samples": (
        DictReplayBuffer._get_samples,
        "reqiba_sb3.algorithms.buffers.gather_samples (the same random draw and values)",
    ),
    "DummyVecEnv.step_wait": (
        DummyVecEnv.step_wait,
        "ReqibaVecEnv.step_wait (this method without the deepcopy of the infos)",
    ),
    "DummyVecEnv._obs_from_buf": (
        DummyVecEnv._obs_from_buf,
        "ReqibaVecEnv._obs_from_buf (copies the arrays with np.copy instead of deepcopy)",
    ),
    "DQN.predict": (DQN.predict, "DoubleDQN.predict (the same epsilon draw)"),
    "DQN.train": (DQN.train, "DoubleDQN.train (Double-DQN targets, the target-Q cache)"),
    "DQN._on_step": (DQN._on_step, "DoubleDQN._on_step (target update every k episodes)"),
    "DQNPolicy.set_training_mode": (
        DQNPolicy.set_training_mode,
        "ReqibaPolicy.set_training_mode (sets the same flags without nn.Module.train)",
    ),
    "BaseModel.set_training_mode": (BaseModel.set_training_mode, "ReqibaPolicy.set_training_mode"),
    "BasePolicy.predict": (BasePolicy.predict, "ReqibaPolicy.greedy_actions (SB3's greedy predict on a batch)"),
}


@pytest.mark.parametrize("name", sorted(WATCHED))
def test_the_sb3_code_we_repeat_is_unchanged(name: str) -> None:
    function, ours = WATCHED[name]
    stored = (SECTIONS / f"{name}.py.txt").read_text()
    installed = textwrap.dedent(inspect.getsource(function))
    assert installed == stored, (
        f"stable-baselines3's {name} differs from the version reqiba_sb3 was written against "
        f"(tests/sb3_sections/{name}.py.txt). Check {ours} against the new code, adapt them, then store "
        "the new source in that file."
    )


def test_every_stored_section_is_watched() -> None:
    stored = {path.name.removesuffix(".py.txt") for path in SECTIONS.glob("*.py.txt")}
    assert stored == set(WATCHED)

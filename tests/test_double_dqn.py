"""DoubleDQN: targets on a hand-built batch, exponential epsilon, target update every k episodes."""

from __future__ import annotations

import gymnasium as gym
import pytest
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from reqiba_sb3 import DoubleDQN
from reqiba_sb3.algorithms import ExponentialEpsilon


class TableQ(th.nn.Module):
    """Q-values looked up by the integer in the first observation entry."""

    def __init__(self, table: list[list[float]]) -> None:
        super().__init__()
        self.table = th.tensor(table)

    def forward(self, obs: th.Tensor) -> th.Tensor:
        return self.table[obs[:, 0].long()]


def short_cartpole() -> gym.Env:
    return gym.wrappers.TimeLimit(gym.make("CartPole-v1").unwrapped, max_episode_steps=10)


def test_double_q_target_on_a_hand_built_batch() -> None:
    model = DoubleDQN("MlpPolicy", short_cartpole(), gamma=0.5, learning_starts=0)
    # next states 0, 1, 2; online and target nets disagree on the best next action in states 0 and 2
    online = [[1.0, 5.0], [3.0, 2.0], [0.0, 9.0]]
    target = [[4.0, 2.0], [7.0, 1.0], [6.0, 3.0]]
    model.q_net, model.q_net_target = TableQ(online), TableQ(target)
    next_obs = th.zeros((3, 4))
    next_obs[:, 0] = th.tensor([0.0, 1.0, 2.0])
    batch = ReplayBufferSamples(
        observations=th.zeros((3, 4)),
        actions=th.zeros((3, 1), dtype=th.long),
        next_observations=next_obs,
        dones=th.tensor([[0.0], [0.0], [1.0]]),
        rewards=th.tensor([[1.0], [2.0], [3.0]]),
    )
    # online argmax: 1, 0, 1 -> target values 2, 7, 3; the third transition is terminal
    expected = th.tensor([[1.0 + 0.5 * 2.0], [2.0 + 0.5 * 7.0], [3.0]])
    th.testing.assert_close(model.td_targets(batch), expected)
    model.double_q = False  # vanilla max target: max of the target net, 4 and 7
    th.testing.assert_close(model.td_targets(batch), th.tensor([[1.0 + 0.5 * 4.0], [2.0 + 0.5 * 7.0], [3.0]]))
    # n-step discounts from the buffer replace gamma
    model.double_q = True
    nstep = batch._replace(discounts=th.tensor([[0.25], [0.0], [0.9]]))
    th.testing.assert_close(model.td_targets(nstep), th.tensor([[1.0 + 0.25 * 2.0], [2.0], [3.0]]))


def test_exponential_epsilon_formula_and_floor() -> None:
    eps = ExponentialEpsilon(1.0, 0.001, 0.995)
    assert eps(0) == 1.0
    assert eps(10) == pytest.approx(0.995**10)
    assert eps(1378) == pytest.approx(0.995**1378) and eps(1378) > 0.001  # the floor is reached at 1379
    assert eps(1379) == 0.001 and eps(5000) == 0.001
    with pytest.raises(ValueError, match="exploration_decay=1.5"):
        ExponentialEpsilon(decay=1.5)


class EpisodeProbe(BaseCallback):
    """Records epsilon and whether the target net equals the online net after each env step."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[tuple[int, float, bool]] = []

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        model = self.model
        same = all(
            th.equal(a, b) for a, b in zip(model.q_net.parameters(), model.q_net_target.parameters(), strict=True)
        )
        self.rows.append((model.episodes_finished, model.exploration_rate, same))


def test_epsilon_decays_per_episode_and_target_updates_every_k_episodes() -> None:
    model = DoubleDQN(
        "MlpPolicy",
        short_cartpole(),
        exploration_schedule="exponential",
        exploration_decay=0.9,
        exploration_final_eps=0.05,
        target_update_episodes=3,
        learning_starts=5,
        batch_size=8,
        train_freq=1,
        gradient_steps=1,
        learning_rate=1e-2,
        seed=0,
    )
    probe = EpisodeProbe()
    model.learn(200, callback=probe)
    episodes = [r[0] for r in probe.rows]
    assert max(episodes) >= 15
    for n, eps, _ in probe.rows:
        assert eps == pytest.approx(max(0.05, 0.9**n))
    # right after a multiple of 3 finished episodes the nets are equal; training then makes them
    # differ, and they are not synchronised anywhere else
    boundaries = 0
    for (n, _, same), (n_next, _, same_next) in zip(probe.rows, probe.rows[1:], strict=False):
        if n_next != n and n_next % 3 == 0:
            assert same_next
            boundaries += 1
        elif not same:
            assert not same_next
    assert boundaries >= 5
    assert sum(not same for _, _, same in probe.rows) > len(probe.rows) // 2


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="exploration_schedule='cosine'"):
        DoubleDQN("MlpPolicy", short_cartpole(), exploration_schedule="cosine")
    with pytest.raises(ValueError, match="target_update_episodes=0"):
        DoubleDQN("MlpPolicy", short_cartpole(), target_update_episodes=0)

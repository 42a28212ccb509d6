"""The training speed-ups change nothing that is learned: each fast path against SB3's generic one.

The exact ones (greedy actions without SB3's observation handling, the flat training-mode switch,
foreach Adam over flat buffers, one ``take`` per stored array when sampling, clipping over the
trainable parameters, the target-Q cache, ``ReqibaVecEnv``) train the same short runs to the same
parameters, bit for bit, as a model that goes through SB3's code for each of them. The frozen stage run once per episode
is equal to the per-step stage up to float32 rounding, and falls back to the per-step stage for
every observation that is not its episode's row.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import DQN
from stable_baselines3.common.buffers import DictReplayBuffer
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv
from stable_baselines3.dqn.policies import DQNPolicy
from torch.nn import functional as F

from reqiba_sb3 import DoubleDQN
from reqiba_sb3.algorithms import FrozenFeatureReplayBuffer, ReqibaVecEnv, TrimmedReplayBuffer
from reqiba_sb3.algorithms.buffers import gather_samples
from reqiba_sb3.algorithms.target_cache import TargetQCache
from reqiba_sb3.envs.observations import LOOKAHEAD_KEY
from reqiba_sb3.policies import PRECOMPUTED_KEY, ReqibaPolicy, reduce_observations
from reqiba_sb3.policies.optimizers import FlatAdam

ENV = {"episode_steps": 20}


# ------------------------------------------------------------------------------ SB3's generic paths
class GenericPolicy(ReqibaPolicy):
    """ReqibaPolicy with SB3's set_training_mode (the recursion through nn.Module.train)."""

    def set_training_mode(self, mode: bool) -> None:
        DQNPolicy.set_training_mode(self, mode)


class GenericFrozenBuffer(FrozenFeatureReplayBuffer):
    def _get_samples(self, batch_inds: np.ndarray, env: Any = None) -> Any:
        return DictReplayBuffer._get_samples(self, batch_inds, env)


class GenericTrimmedBuffer(TrimmedReplayBuffer):
    def _get_samples(self, batch_inds: np.ndarray, env: Any = None) -> Any:
        return DictReplayBuffer._get_samples(self, batch_inds, env)


class GenericDoubleDQN(DoubleDQN):
    """DoubleDQN through SB3's code: SB3's DQN.predict, and the gradient step as it was written before
    the speed-ups (targets computed on every batch, the gradient norm clipped over all parameters)."""

    def predict(self, *args: Any, **kwargs: Any) -> Any:
        return DQN.predict(self, *args, **kwargs)

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        for _ in range(gradient_steps):
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            target_q_values = self.td_targets(replay_data)
            current_q_values = th.gather(self.q_net(replay_data.observations), dim=1, index=replay_data.actions.long())
            loss = F.smooth_l1_loss(current_q_values, target_q_values)
            self.policy.optimizer.zero_grad()
            loss.backward()
            th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
            self.policy.optimizer.step()
        self._n_updates += gradient_steps


def train_pair(
    interference: str, rule: str, steps: int, n_envs: int = 1, **overrides: Any
) -> tuple[DoubleDQN, DoubleDQN]:
    """The same short run (20-step episodes, a 150-transition buffer that wraps around, a target update
    every 2 episodes, epsilon decaying to 0.05) through the fast paths and through SB3's."""
    kwargs: dict[str, Any] = {
        "learning_starts": 40,
        "batch_size": 32,
        "buffer_size": 150,
        "train_freq": 2,
        "target_update_episodes": 2,
        "exploration_schedule": "exponential",
        "exploration_decay": 0.7,
        "exploration_final_eps": 0.05,
        "frozen_stage_per_episode": False,  # the per-episode stage is equal to rounding only (tested below)
        "seed": 4,
        **overrides,
    }
    env_kwargs = {**ENV, "candidate_rule": rule, **({"lookahead_steps": 4} if rule == "lookahead" else {})}
    extractor = {"interference": interference}
    fast = DoubleDQN(
        "ReqibaPolicy",
        make_vec_env("reqiba_sb3:Reqiba-v0", n_envs, seed=4, env_kwargs=env_kwargs, vec_env_cls=ReqibaVecEnv),
        policy_kwargs={"features_extractor_kwargs": extractor},
        **kwargs,
    )
    fast.learn(steps)
    generic_buffer = GenericFrozenBuffer if interference == "ipnn" else GenericTrimmedBuffer
    generic = GenericDoubleDQN(
        GenericPolicy,
        make_vec_env("reqiba_sb3:Reqiba-v0", n_envs, seed=4, env_kwargs=env_kwargs, vec_env_cls=DummyVecEnv),
        policy_kwargs={"features_extractor_kwargs": extractor, "optimizer_kwargs": {"foreach": False}},
        replay_buffer_class=generic_buffer,
        # the generic buffer computes the features in every gradient step (no stored features)
        replay_buffer_kwargs={"keys": fast.policy.observation_keys}
        if interference != "ipnn"
        else {"store_features": False},
        cache_target_q=False,
        **kwargs,
    )
    generic.learn(steps)
    return fast, generic


@pytest.mark.parametrize(
    ("interference", "rule", "n_envs"),
    [
        ("ipnn", "paper", 1),
        pytest.param("ipnn", "predicted_sinr", 2, marks=pytest.mark.slow),
        pytest.param("none", "paper", 1, marks=pytest.mark.slow),
        pytest.param("ipnn", "lookahead", 1, marks=pytest.mark.slow),
    ],
)
def test_the_fast_paths_train_exactly_like_sb3s(interference: str, rule: str, n_envs: int) -> None:
    fast, generic = train_pair(interference, rule, 300, n_envs)
    assert fast.policy.optimizer.defaults["foreach"] is True and generic.policy.optimizer.defaults["foreach"] is False
    assert isinstance(fast.policy.optimizer, FlatAdam) and fast.policy.optimizer._layout is not None  # flat steps ran
    assert fast._n_updates == generic._n_updates >= 60 and fast.episodes_finished == generic.episodes_finished
    assert fast.replay_buffer.full  # the buffer wrapped around: slots were written again
    cache = fast._target_cache
    assert cache is not None and 0 < cache.computed_rows < cache.served_rows  # the cache served most targets
    if interference == "ipnn":  # stored features on one side only: the extractor is skipped, not changed
        assert fast.replay_buffer.stores_features and not generic.replay_buffer.stores_features
    fast_state, generic_state = fast.policy.state_dict(), generic.policy.state_dict()
    assert fast_state.keys() == generic_state.keys()
    for key in fast_state:
        assert th.equal(fast_state[key], generic_state[key]), key
    fast_opt, generic_opt = fast.policy.optimizer.state_dict()["state"], generic.policy.optimizer.state_dict()["state"]
    for index in fast_opt:
        for name in ("exp_avg", "exp_avg_sq"):
            assert th.equal(fast_opt[index][name], generic_opt[index][name])


# ------------------------------------------------------------------------------ the pieces
def test_the_flat_training_mode_switch_sets_what_sb3_sets(make_small_env: Callable[[], gym.Env]) -> None:
    env = make_small_env()
    policies = [cls(env.observation_space, env.action_space, lambda _: 1e-3) for cls in (ReqibaPolicy, GenericPolicy)]
    for mode in (True, False, True, True, False):
        for policy in policies:
            policy.set_training_mode(mode)
        flags = [[m.training for m in p.modules()] for p in policies]
        assert flags[0] == flags[1]
        assert policies[0].q_net.training is mode and policies[0].q_net.features_extractor.ipnn.training is False
        assert policies[0].q_net_target.training is False  # SB3 leaves the target network alone


class DropoutHead(th.nn.Dropout):
    def train(self, mode: bool = True) -> DropoutHead:  # an override the flat switch cannot know
        return super().train(mode)


def test_a_module_with_its_own_train_gets_sb3s_recursion(make_small_env: Callable[[], gym.Env]) -> None:
    env = make_small_env()
    policy = ReqibaPolicy(env.observation_space, env.action_space, lambda _: 1e-3)
    policy.q_net.shared.append(DropoutHead())
    policy._mode_switch = None
    assert policy._flat_mode_switch() is None
    policy.set_training_mode(True)
    assert policy.q_net.shared[-1].training is True and policy.q_net.features_extractor.ipnn.training is False


def test_greedy_actions_are_sb3s_deterministic_predict(make_small_env: Callable[[], gym.Env]) -> None:
    model = DoubleDQN("ReqibaPolicy", make_small_env(), seed=1, learning_starts=10)
    env = make_small_env()
    rows = []
    obs, _ = env.reset(seed=3)
    for step in range(20):
        rows.append(obs)
        obs, *_ = env.step(step % 10)
    raw = {k: np.stack([row[k] for row in rows]) for k in rows[0]}
    reduced = reduce_observations(model.policy.frozen_stage, raw)
    for batch in (raw, reduced, {k: v[:1] for k, v in raw.items()}):
        expected, _ = model.policy.predict(batch, deterministic=True)
        np.testing.assert_array_equal(model.policy.greedy_actions(batch), expected)
        np.testing.assert_array_equal(model.predict(batch, deterministic=True)[0], expected)
    # one observation without a batch axis goes through SB3's own handling
    single, _ = model.predict(rows[0], deterministic=True)
    assert single.shape == () and int(single) == int(
        model.policy.greedy_actions({k: v[None] for k, v in rows[0].items()})[0]
    )


def test_epsilon_draws_are_sb3s(make_small_env: Callable[[], gym.Env]) -> None:
    model = DoubleDQN("ReqibaPolicy", make_small_env(), seed=1)
    model.exploration_rate = 0.5
    obs, _ = make_small_env().reset(seed=0)
    batch = {k: np.stack([v, v, v]) for k, v in obs.items()}
    np.random.seed(7)  # noqa: NPY002  (SB3 draws from NumPy's global generator)
    model.action_space.seed(7)
    ours = [model.predict(batch)[0] for _ in range(30)]
    np.random.seed(7)  # noqa: NPY002  (SB3 draws from NumPy's global generator)
    model.action_space.seed(7)
    theirs = [DQN.predict(model, batch)[0] for _ in range(30)]
    for a, b in zip(ours, theirs, strict=True):
        np.testing.assert_array_equal(a, b)
    assert len({tuple(a) for a in ours}) > 2  # both branches were taken


def test_adam_is_foreach_unless_the_user_says_otherwise(make_small_env: Callable[[], gym.Env]) -> None:
    env = make_small_env()
    for kwargs, expected in (({}, True), ({"foreach": False}, False), ({"fused": False}, None)):
        policy = ReqibaPolicy(env.observation_space, env.action_space, lambda _: 1e-3, optimizer_kwargs=kwargs)
        assert policy.optimizer.defaults["foreach"] is expected
        assert "foreach" not in policy.optimizer_kwargs or kwargs  # the saved kwargs are the user's


@pytest.mark.parametrize("n_envs", [1, 3])
def test_gather_samples_draws_and_returns_what_sb3_does(n_envs: int, make_small_env: Callable[[], gym.Env]) -> None:
    env = make_small_env()
    buffer = DictReplayBuffer(50, env.observation_space, env.action_space, n_envs=n_envs)
    rng = np.random.default_rng(0)
    for _ in range(40):
        obs = {k: rng.random((n_envs, *s.shape)).astype(np.float32) for k, s in env.observation_space.spaces.items()}
        nxt = {k: rng.random((n_envs, *s.shape)).astype(np.float32) for k, s in env.observation_space.spaces.items()}
        infos = [{"TimeLimit.truncated": bool(rng.random() < 0.3)} for _ in range(n_envs)]
        buffer.add(obs, nxt, rng.integers(10, size=n_envs), rng.random(n_envs), rng.random(n_envs) < 0.2, infos)
    batch_inds = np.random.default_rng(1).integers(0, buffer.buffer_size, size=64)  # slots per env: 50 // n_envs
    np.random.seed(5)  # noqa: NPY002  (SB3 draws from NumPy's global generator)
    ours = gather_samples(buffer, batch_inds)
    after_ours = np.random.rand()  # noqa: NPY002
    np.random.seed(5)  # noqa: NPY002  (SB3 draws from NumPy's global generator)
    theirs = buffer._get_samples(batch_inds)
    assert np.random.rand() == after_ours  # noqa: NPY002  (the same draws)
    for a, b in zip(ours, theirs, strict=True):
        if isinstance(a, dict):
            assert a.keys() == b.keys() and all(th.equal(a[k], b[k]) for k in a)
        elif a is not None:
            assert th.equal(a, b)


def test_the_vec_env_returns_what_dummy_vec_env_returns_without_copying_infos() -> None:
    envs = [
        make_vec_env("reqiba_sb3:Reqiba-v0", 2, seed=9, env_kwargs=ENV, vec_env_cls=cls)
        for cls in (ReqibaVecEnv, DummyVecEnv)
    ]
    first = [env.reset() for env in envs]
    assert all(np.array_equal(first[0][k], first[1][k]) for k in first[0])
    for step in range(45):  # two episode ends
        actions = np.array([step % 10, (3 * step) % 10])
        (obs_a, rew_a, done_a, infos_a), (obs_b, rew_b, done_b, infos_b) = (env.step(actions) for env in envs)
        assert all(np.array_equal(obs_a[k], obs_b[k]) for k in obs_a)
        np.testing.assert_array_equal(rew_a, rew_b)
        np.testing.assert_array_equal(done_a, done_b)
        for info_a, info_b in zip(infos_a, infos_b, strict=True):
            assert info_a.keys() == info_b.keys()
            for key, value in info_a.items():
                if key == "episode":  # Monitor's episode record: its "t" is the wall time
                    assert value["r"] == info_b[key]["r"] and value["l"] == info_b[key]["l"]
                elif isinstance(value, dict):
                    assert all(np.array_equal(value[k], info_b[key][k]) for k in value)
                else:
                    np.testing.assert_array_equal(value, info_b[key])
        assert infos_a[0] is envs[0].buf_infos[0]  # no copy: the env's own dict
        assert infos_a is not envs[0].buf_infos  # a new list


# ------------------------------------------------------------------------------ target-Q cache
def test_small_refresh_passes_train_exactly_like_sb3s() -> None:
    # batches of 160 rows: refresh passes of SMALL_PASS_ROWS (64) rows where this BLAS gives the same values
    fast, generic = train_pair("ipnn", "paper", 500, batch_size=160, buffer_size=400, learning_starts=200)
    cache = fast._target_cache
    assert cache is not None and cache._small_pass is not None  # checked once enough rows were stored
    assert fast._n_updates == generic._n_updates >= 100
    fast_state, generic_state = fast.policy.state_dict(), generic.policy.state_dict()
    for key in fast_state:
        assert th.equal(fast_state[key], generic_state[key]), key


def test_the_target_cache_serves_what_the_target_network_gives(make_small_env: Callable[[], gym.Env]) -> None:
    model = DoubleDQN("ReqibaPolicy", make_small_env(), seed=0, learning_starts=10**6, buffer_size=120, batch_size=16)
    model.learn(200)  # 200 transitions in 120 slots: wrapped around, no training
    buffer = model.replay_buffer
    cache = TargetQCache(buffer, 10, batch_size=16)

    def check() -> None:
        sample = buffer.sample(16)
        with th.no_grad():
            expected = model.q_net_target(sample.next_observations)
        assert th.equal(cache.target_q(model.q_net_target), expected)

    check()
    computed = cache.computed_rows
    assert computed % 16 == 0 and computed >= 16
    check()
    assert cache.served_rows == 32
    with th.no_grad():  # a target update: every value is recomputed
        for p in model.q_net_target.parameters():
            p.mul_(0.5)
    before = cache.computed_rows
    check()
    assert cache.computed_rows > before
    obs, _ = make_small_env().reset(seed=11)  # a slot written again is recomputed
    slot = buffer.pos
    raw = {k: v[None] for k, v in obs.items()}
    buffer.add(raw, raw, np.array([2]), np.array([1.0]), np.array([False]), [{}])
    assert buffer.write_count[slot] == 2
    for _ in range(20):
        check()


def test_the_target_cache_is_off_for_the_raw_ablation_and_vec_normalize(make_small_env: Callable[[], gym.Env]) -> None:
    raw = DoubleDQN(
        "ReqibaPolicy",
        make_small_env(),
        policy_kwargs={"features_extractor_kwargs": {"interference": "raw"}},
        learning_starts=20,
        batch_size=8,
    )
    raw.learn(30)
    assert raw._target_cache is None
    plain = DoubleDQN("ReqibaPolicy", make_small_env(), learning_starts=20, batch_size=8, cache_target_q=False)
    plain.learn(30)
    assert plain._target_cache is None


# ------------------------------------------------------------------------------ the stage once per episode
def per_step_reduction(model: DoubleDQN, obs: dict[str, np.ndarray]) -> np.ndarray:
    return reduce_observations(model.policy.frozen_stage, obs)[PRECOMPUTED_KEY]


@pytest.mark.parametrize(
    ("rule", "extra"),
    [("paper", {}), ("predicted_sinr", {}), ("lookahead", {"lookahead_steps": 4})],
)
def test_the_stage_once_per_episode_equals_the_per_step_stage_to_rounding(rule: str, extra: dict[str, Any]) -> None:
    env_kwargs = {**ENV, "candidate_rule": rule, **extra}
    model = DoubleDQN(
        "ReqibaPolicy",
        make_vec_env("reqiba_sb3:Reqiba-v0", 1, seed=3, env_kwargs=env_kwargs),
        seed=3,
        learning_starts=10**6,
        buffer_size=400,
    )
    model.learn(300)
    cache = model._stage_cache
    stored = model.replay_buffer
    assert cache.hits + cache.misses == 1 + 300 + 15
    if rule == "paper":
        assert cache.misses == 0  # every observation is its episode's row
    else:
        assert 0 < cache.misses < 0.5 * cache.hits  # the serving slot replaced: those go through the stage
    # the stored i_zeta equal the per-step stage's to float32 rounding, most of them exactly
    env = make_vec_env("reqiba_sb3:Reqiba-v0", 1, seed=3, env_kwargs=env_kwargs)
    obs = env.reset()
    values = []
    for i in range(120):
        stage_output = per_step_reduction(model, obs)
        values.append((stored.observations[PRECOMPUTED_KEY][i], stage_output))
        if LOOKAHEAD_KEY in obs:  # the look-ahead rates pass through the stage as they arrived
            np.testing.assert_array_equal(stored.observations[LOOKAHEAD_KEY][i], obs[LOOKAHEAD_KEY])
        obs, *_ = env.step(stored.actions[i, 0])
    assert (LOOKAHEAD_KEY in stored.observations) == bool(extra)
    got = np.stack([v[0] for v in values])
    want = np.stack([v[1] for v in values]).reshape(got.shape)
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-5)
    assert np.mean(got == want) > 0.98


class Shifted(gym.ObservationWrapper):
    """Moves every interferer 1 m further: no observation is its episode's row."""

    def observation(self, observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        moved = dict(observation)
        moved["interferer_distance_m"] = observation["interferer_distance_m"] + observation["interferer_mask"]
        return moved


def test_observations_unlike_their_episode_row_go_through_the_stage() -> None:
    env = make_vec_env("reqiba_sb3:Reqiba-v0", 1, seed=0, env_kwargs=ENV, wrapper_class=Shifted)
    model = DoubleDQN("ReqibaPolicy", env, seed=0, learning_starts=10**6, buffer_size=200)
    calls = [0]
    model.policy.frozen_stage.ipnn.register_forward_hook(lambda *_: calls.__setitem__(0, calls[0] + 1))
    model.learn(100)
    cache = model._stage_cache
    assert cache.hits == 0 and cache.misses == 1 + 100 + 5
    # one batch for the first episode, which never matched; then the env is no longer cached
    assert calls[0] == 1 + (1 + 100 + 5)

"""Reqiba-v0: registration, checkers, determinism, episode bookkeeping, errors, vector envs, rendering."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import reqiba_sb3
from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.envs import EPISODE_INFO_KEY, ReqibaEnv, Scenario

SMALL = {"episode_steps": 20}


def run_episode(env: gym.Env, seed: int, policy=None) -> tuple[list, list[float], list[dict]]:
    obs, info = env.reset(seed=seed)
    observations, rewards, infos = [obs], [], [info]
    rng = np.random.default_rng(seed)
    done = False
    while not done:
        action = policy(obs, info) if policy else int(rng.integers(env.action_space.n))
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        rewards.append(reward)
        infos.append(info)
        done = terminated or truncated
    return observations, rewards, infos


def test_import_registers_without_torch_and_make_works_without_import() -> None:
    code = (
        "import sys, gymnasium as gym\n"
        "env = gym.make('reqiba_sb3:Reqiba-v0', uav_height_m=50)\n"
        "assert 'torch' not in sys.modules, 'registration imported torch'\n"
        "obs, _ = env.reset(seed=0)\n"
        "assert float(obs['height_m'][0]) == 50.0\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"
    assert reqiba_sb3.ENV_ID in gym.registry


def test_gymnasium_and_sb3_checkers_pass() -> None:
    gym_check_env(gym.make("Reqiba-v0", render_mode="rgb_array", **SMALL).unwrapped)
    with pytest.warns(UserWarning, match="unconventional shape"):  # the (zeta, xi) matrices are 2-D on purpose
        sb3_check_env(ReqibaEnv(**SMALL))


def test_same_seed_same_episode_different_seed_differs() -> None:
    env1, env2 = gym.make("Reqiba-v0", **SMALL), gym.make("Reqiba-v0", **SMALL)
    o1, r1, i1 = run_episode(env1, 7)
    o2, r2, i2 = run_episode(env2, 7)
    assert r1 == r2
    for a, b in zip(o1, o2, strict=True):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])
    for a, b in zip(i1, i2, strict=True):
        assert a.keys() == b.keys()
        for key in a:
            np.testing.assert_array_equal(np.asarray(a[key], dtype=object), np.asarray(b[key], dtype=object))
    _, r3, _ = run_episode(env1, 8)
    assert r3 != r1


def test_episode_length_final_flag_and_summary() -> None:
    env = ReqibaEnv(**SMALL)
    obs, rewards, infos = run_episode(env, 3)
    assert len(rewards) == 20
    assert [float(o["final_step"][0]) for o in obs[:-1]] == [0.0] * 19 + [1.0]
    summary = infos[-1][EPISODE_INFO_KEY]
    assert all(EPISODE_INFO_KEY not in i for i in infos[:-1])
    assert summary["throughput"] == pytest.approx(sum(rewards))
    assert summary["rate"] == pytest.approx(sum(i["rate"] for i in infos[1:]))
    assert summary["handovers"] == sum(i["handover"] for i in infos[1:])
    assert summary["handover_rate_per_min"] == pytest.approx(60 * summary["handovers"] / 20.0)
    assert summary["normalised_throughput"] == pytest.approx(summary["throughput"] / summary["closest_throughput"])
    with pytest.raises(RuntimeError, match="finished episode"):
        env.step(0)


def test_reward_handover_and_serving_flag_follow_the_definitions() -> None:
    cfg = ReqibaConfig(episode_steps=30, handover_penalty=0.25)
    env = ReqibaEnv(cfg)
    obs, info = env.reset(seed=1)
    previous = env.initial_bs
    rng = np.random.default_rng(0)
    for _ in range(30):
        cand = info["candidate_bs"]
        np.testing.assert_array_equal(obs["serving"], (cand == previous).astype(np.float32))
        slot = int(rng.integers(10))
        expected_rate = np.log2(1 + info["candidate_sinr"][slot])
        obs, reward, terminated, _, info = env.step(slot)
        assert info["bs_id"] == cand[slot]
        assert info["handover"] == (cand[slot] != previous)
        assert reward == pytest.approx(expected_rate * (0.25 if info["handover"] else 1.0))
        assert info["sinr_db"] == pytest.approx(10 * np.log10(2 ** info["rate"] - 1), rel=1e-9)
        previous = cand[slot]
    assert terminated


def test_closest_policy_matches_the_closest_totals() -> None:
    env = ReqibaEnv(**SMALL)
    _, _rewards, infos = run_episode(env, 5, policy=lambda obs, info: 0)
    s = infos[-1][EPISODE_INFO_KEY]
    assert s["throughput"] == pytest.approx(s["closest_throughput"])
    assert s["handovers"] == s["closest_handovers"]
    assert s["normalised_throughput"] == pytest.approx(1.0)


@pytest.mark.parametrize("mode", ["closest", "strongest"])
def test_initial_association_modes(mode: str) -> None:
    env = ReqibaEnv(initial_association=mode, **SMALL)
    obs, info = env.reset(seed=0)
    slot = 0 if mode == "closest" else 5
    assert env.initial_bs == info["candidate_bs"][slot]
    assert obs["serving"][slot] == 1.0


def test_observations_inside_declared_space_and_info_matches_obs() -> None:
    env = ReqibaEnv(**SMALL)
    obs, _info = env.reset(seed=2)
    sc = env.scenario
    assert env.observation_space.contains(obs)
    np.testing.assert_allclose(obs["candidate_distance_m"], sc.horizontal_m[0, sc.candidates(0)], rtol=1e-6)
    mask = obs["interferer_mask"].astype(bool)
    assert np.all(obs["interferer_distance_m"][~mask] == 0) and np.all(obs["interferer_los"][~mask] == 0)
    for row, row_mask in zip(obs["interferer_distance_m"], mask, strict=True):
        n_real = int(row_mask.sum())
        assert row_mask[:n_real].all()  # real entries first, closest first
        assert np.all(np.diff(row[:n_real]) >= 0)


def test_reset_on_a_given_scenario() -> None:
    cfg = ReqibaConfig(**SMALL)
    sc = Scenario.generate(cfg, np.random.default_rng(0))
    env = ReqibaEnv(cfg)
    env.reset(seed=0, options={"scenario": sc})
    assert env.scenario is sc
    with pytest.raises(ValueError, match="this env's config"):
        env.reset(options={"scenario": Scenario.generate(ReqibaConfig(), np.random.default_rng(0))})
    with pytest.raises(ValueError, match=r"unknown reset option\(s\) \['foo'\]"):
        env.reset(options={"foo": 1})


@pytest.mark.parametrize("action", [10, -1, 2.5, "3", None, True, np.array([1, 2])])
def test_bad_actions_are_clear_errors(action: object) -> None:
    env = ReqibaEnv(**SMALL)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action="):
        env.step(action)


def test_integer_like_actions_are_accepted() -> None:
    env = ReqibaEnv(**SMALL)
    env.reset(seed=0)
    for action in (np.int64(3), np.array(3), np.array([3]), 3):
        env.step(action)


def test_step_before_reset_and_bad_kwargs() -> None:
    with pytest.raises(RuntimeError, match="before reset"):
        ReqibaEnv().step(0)
    with pytest.raises(ValueError, match=r"unknown ReqibaConfig field\(s\) \['height'\]"):
        gym.make("Reqiba-v0", height=10)
    with pytest.raises(ValueError, match="handover_penalty=2"):
        gym.make("Reqiba-v0", handover_penalty=2)
    with pytest.raises(ValueError, match="render_mode='video'"):
        ReqibaEnv(render_mode="video")


def test_async_vector_env_and_subproc_vec_env() -> None:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    envs = gym.make_vec("Reqiba-v0", num_envs=2, vectorization_mode="async", **SMALL)
    obs, _ = envs.reset(seed=[1, 2])
    assert obs["interferer_distance_m"].shape == (2, 10, 125)
    obs, rewards, term, _trunc, infos = envs.step(np.array([0, 1]))
    assert rewards.shape == (2,) and not term.any()
    envs.close()
    # subprocesses start fresh interpreters: the "module:id" form imports reqiba_sb3 there
    venv = make_vec_env("reqiba_sb3:Reqiba-v0", n_envs=2, seed=0, vec_env_cls=SubprocVecEnv, env_kwargs=SMALL)
    venv.reset()
    ends = 0
    for _ in range(20):
        _, _, dones, infos = venv.step(np.array([0, 0]))
        ends += sum(EPISODE_INFO_KEY in i for i in infos)
    assert ends == 2 and dones.all()
    venv.close()


def test_render_rgb_array() -> None:
    env = ReqibaEnv(render_mode="rgb_array", **SMALL)
    env.reset(seed=0)
    env.step(0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 10  # something was drawn
    env.step(5)
    second = env.render()
    assert second.shape == frame.shape and np.any(second != frame)
    env.close()

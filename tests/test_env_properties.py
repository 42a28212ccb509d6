"""Property test over the paper's test ranges: observations finite, float32 and inside the space."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.envs import ReqibaEnv

configs = st.builds(
    ReqibaConfig,
    uav_height_m=st.floats(20.0, 200.0),
    bs_density_per_km2=st.floats(1.0, 10.0),
    building_density_per_km2=st.floats(100.0, 1000.0),
    beamwidth_deg=st.floats(30.0, 90.0),
    handover_penalty=st.floats(0.0, 1.0),
    turn_probability=st.floats(0.0, 1.0),
    episode_steps=st.integers(1, 12),
)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cfg=configs, seed=st.integers(0, 2**31 - 1), actions=st.lists(st.integers(0, 9), min_size=12, max_size=12))
def test_observations_are_finite_float32_and_in_bounds(cfg: ReqibaConfig, seed: int, actions: list[int]) -> None:
    env = ReqibaEnv(cfg)
    obs, info = env.reset(seed=seed)
    space = env.observation_space
    for step in range(cfg.episode_steps):
        for key, value in obs.items():
            assert value.dtype == np.float32, key
            assert np.all(np.isfinite(value)), key
            assert space[key].contains(value), (key, value.min(), value.max())
        obs, reward, terminated, truncated, info = env.step(actions[step])
        assert np.isfinite(reward) and reward >= 0.0
        assert np.all(np.isfinite(info["candidate_sinr"])) and np.all(info["candidate_sinr"] >= 0)
        assert terminated == (step == cfg.episode_steps - 1) and not truncated
    assert space.contains(obs)

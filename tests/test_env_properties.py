"""Property test over the paper's test ranges: observations finite, float32 and inside the space."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.config import CANDIDATE_RULES
from reqiba_sb3.envs import ReqibaEnv
from reqiba_sb3.experiments.sweep.definitions import SWEEPS


def config_of(candidate_rule: str, lookahead_steps: int, episode_steps: int, **fields: float) -> ReqibaConfig:
    """A config; the look-ahead (docs/lookahead.md) runs with every rule, the look-ahead rule needs K >= 1."""
    k = min(max(lookahead_steps, int(candidate_rule == "lookahead")), episode_steps)
    return ReqibaConfig(**fields, episode_steps=episode_steps, candidate_rule=candidate_rule, lookahead_steps=k)


configs = st.builds(
    config_of,
    **{d.field: st.floats(*d.paper_range) for d in SWEEPS.values()},  # the paper's test ranges (Table I)
    episode_steps=st.integers(1, 12),
    candidate_rule=st.sampled_from(CANDIDATE_RULES),
    lookahead_steps=st.sampled_from([0, 0, 1, 4]),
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

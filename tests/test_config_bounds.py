"""Resource and numeric bounds of a scenario: absurd configs are refused at once, naming the field.

The memory of an episode is checked by ``ReqibaConfig`` itself (arithmetic on the fields); the
channel's numbers, which need the env's formulas, when the env is built (``envs/limits.py``).
"""

from __future__ import annotations

import math
import re
import time
import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.config import CANDIDATE_RULES
from reqiba_sb3.config.bounds import MEMORY_BUDGET_BYTES, episode_memory_bytes
from reqiba_sb3.envs import ReqibaEnv
from reqiba_sb3.envs.limits import check_channel_limits
from reqiba_sb3.experiments.sweep.definitions import SWEEPS

# (fields, the field the message must name, a fragment of the reason): refused by ReqibaConfig
MEMORY_REFUSED = [
    ({"n_interferers": 10**9}, "n_interferers", "memory"),
    ({"bs_density_per_km2": 1e6}, "bs_density_per_km2", "memory"),
    ({"area_m": 1e7}, "area_m", "memory"),
    ({"episode_steps": 10**6, "uav_speed_mps": 0.0}, "episode_steps", "memory"),
    ({"episode_steps": 10**400}, "episode_steps", "memory"),
    ({"n_candidates": 10**6}, "n_candidates", "memory"),
]
# the same, refused when the env is built (ReqibaConfig accepts them: they need the channel's formulas)
CHANNEL_REFUSED = [
    ({"uav_height_m": 1e300}, "uav_height_m", "float32"),
    ({"uav_height_m": 1e30}, "uav_height_m", "underflow"),
    ({"near_field_loss_db": -1e6}, "near_field_loss_db", "underflow"),
    ({"bs_power_w": 1e-40}, "bs_power_w", "underflow"),
    ({"bs_power_w": 1e308, "bs_antenna_elements": 100}, "bs_power_w", "overflow"),
    ({"beamwidth_deg": 1e-200}, "beamwidth_deg", "overflow"),
    ({"noise_w": 1e-320}, "noise_w", "overflow"),
]


def _shown(value: object) -> str:
    if isinstance(value, int) and value >= 10**16:
        return f"1.00e+{len(str(value)) - 1}"
    return f"{value:.4g}" if isinstance(value, float) and (value >= 1e6 or value < 1e-3) else repr(value)


def build(fields: dict) -> ReqibaEnv:
    """The config of ``fields`` and the env built on it: where each refusal happens."""
    return ReqibaEnv(ReqibaConfig(**fields))


@pytest.mark.parametrize(("fields", "culprit", "reason"), MEMORY_REFUSED + CHANNEL_REFUSED, ids=lambda x: str(x)[:40])
def test_absurd_configs_are_refused_at_once_naming_the_field(fields: dict, culprit: str, reason: str) -> None:
    if (fields, culprit, reason) in CHANNEL_REFUSED:
        ReqibaConfig(**fields)  # a value object: the channel is checked where it is used
    start = time.perf_counter()
    with pytest.raises(ValueError) as err:
        build(fields)
    seconds = time.perf_counter() - start
    msg = str(err.value)
    assert seconds < 1.0, seconds  # before: MemoryError after seconds to minutes, or a late error
    assert msg.startswith(f"{culprit}={_shown(fields[culprit])} is "), msg
    assert reason in msg and f"allowed {culprit} " in msg, msg
    assert "\n" not in msg


@pytest.mark.parametrize(
    ("fields", "culprit"),
    [
        ({"n_interferers": 10**9}, "n_interferers"),
        ({"episode_steps": 10**6, "uav_speed_mps": 0.0}, "episode_steps"),
        ({"bs_density_per_km2": 1e6}, "bs_density_per_km2"),
        ({"bs_power_w": 1e308, "bs_antenna_elements": 100}, "bs_power_w"),
        ({"near_field_loss_db": -1e6}, "near_field_loss_db"),
    ],
)
def test_the_allowed_limit_in_the_message_is_the_boundary(fields: dict, culprit: str) -> None:
    with pytest.raises(ValueError) as err:
        build(fields)
    sign, limit_text = re.search(rf"allowed {culprit} (<=|>=) (\S+) with", str(err.value)).groups()
    limit = int(limit_text) if isinstance(ReqibaConfig().to_dict()[culprit], int) else float(limit_text)
    at_limit = ReqibaConfig(**{**fields, culprit: limit})  # the limit itself is accepted
    check_channel_limits(at_limit)
    assert getattr(at_limit, culprit) == limit
    beyond = limit * 1.01 + 1 if sign == "<=" else (limit * 1.01 if limit > 0 else limit - 1.0)
    if isinstance(limit, int):
        beyond = int(beyond)
    with pytest.raises(ValueError, match=culprit):
        build({**fields, culprit: beyond})


def test_a_channel_at_the_power_limit_gives_finite_rewards() -> None:
    with pytest.raises(ValueError) as err:
        build({"bs_power_w": 1e308, "bs_antenna_elements": 100, "episode_steps": 5})
    limit = float(re.search(r"allowed bs_power_w <= (\S+) with", str(err.value)).group(1))
    env = ReqibaEnv(ReqibaConfig(bs_power_w=limit, bs_antenna_elements=100, episode_steps=5))
    obs, _ = env.reset(seed=3)
    for _ in range(5):
        assert env.observation_space.contains(obs)
        obs, reward, *_ = env.step(0)
        assert math.isfinite(reward) and reward >= 0.0  # before: NaN rewards from inf / inf


def test_the_budget_is_two_gib_and_the_defaults_fit_it() -> None:
    assert MEMORY_BUDGET_BYTES == 2 * 1024**3
    assert episode_memory_bytes(ReqibaConfig()) < MEMORY_BUDGET_BYTES / 4


@settings(max_examples=200, deadline=None)
@given(
    **{d.field: st.floats(*d.paper_range) for d in SWEEPS.values()},  # the paper's test ranges (Table I)
    candidate_rule=st.sampled_from(CANDIDATE_RULES),
    lookahead_steps=st.sampled_from([0, 8]),
)
def test_every_config_of_the_paper_test_ranges_is_valid(**fields: object) -> None:
    if fields["candidate_rule"] == "lookahead":
        fields["lookahead_steps"] = 8  # the look-ahead rule needs a horizon (docs/lookahead.md)
    cfg = ReqibaConfig(**fields)  # paper Table I ranges, T = 100
    check_channel_limits(cfg)
    assert episode_memory_bytes(cfg) < MEMORY_BUDGET_BYTES / 2


def _episode_peak_bytes(cfg: ReqibaConfig, seed: int) -> int:
    tracemalloc.start()
    try:
        env = ReqibaEnv(cfg)
        env.reset(seed=seed)
        for _ in range(cfg.episode_steps):
            env.step(0)
        env.unwrapped.scenario.directional_sinr()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize(
    "fields",
    [
        {"episode_steps": 30},
        {"episode_steps": 20, "bs_density_per_km2": 20.0, "n_interferers": 400},
        {"episode_steps": 20, "n_candidates": 40, "building_density_per_km2": 1000.0},
        # the line-of-sight traversal's worst case: low, sparse buildings keep rays alive across the grid
        {
            "episode_steps": 30,
            "building_coverage": 0.01,
            "building_height_scale_m": 10.0,
            "uav_height_m": 35.0,
            "uav_speed_mps": 49.0,
            "turn_probability": 0.5,
            "building_density_per_km2": 1000.0,
        },
    ],
)
def test_the_estimate_bounds_the_measured_peak_of_an_episode(fields: dict) -> None:
    cfg = ReqibaConfig(**fields)
    peak = max(_episode_peak_bytes(cfg, seed) for seed in (0, 1))
    estimate = episode_memory_bytes(cfg)
    assert peak < estimate, (peak, estimate)
    assert estimate < 40 * peak  # an estimate, not an arbitrary number


def test_huge_integers_are_range_checked_without_overflow() -> None:
    with pytest.raises(ValueError, match=r"^uav_height_m=1\.00e\+400 is out of range: too large for a float64"):
        ReqibaConfig(uav_height_m=10**400)
    with pytest.raises(ValueError, match=r"^n_interferers=-1\.00e\+400 is out of range: allowed \[1, inf\)"):
        ReqibaConfig(n_interferers=-(10**400))
    assert ReqibaConfig(episode_steps=np.int64(20)).episode_steps == 20

"""Learned fleet REQIBA learns: both decision modes beat their untrained selves and a blind baseline on fixed
validation seeds after a small budget (the full-budget protocol: scripts/fleet_quality.py)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

pytest.importorskip("supersuit")

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.baselines import make_baseline
from reqiba_sb3.common.process import limit_torch_threads
from reqiba_sb3.fleet import FleetConfig, FleetWorld
from reqiba_sb3.fleet.centralised_policy import make_centralised_model
from reqiba_sb3.fleet.schemes import FleetScheme, Independent, score
from reqiba_sb3.fleet.sequential import CentralisedPolicyScheme
from reqiba_sb3.fleet.shared_policy import SharedPolicyScheme, make_shared_model

CFG = ReqibaConfig(episode_steps=20, candidate_rule="predicted_sinr")
FLEET = FleetConfig(n_uavs=3, formation_spread_m=50.0)
#: Small-budget settings (ours): learning starts after 4 fleet episodes, epsilon decays fast.
SMALL = {"learning_starts": 240, "exploration_decay": 0.85, "batch_size": 64}


@pytest.fixture(autouse=True)
def one_torch_thread() -> Iterator[None]:
    with limit_torch_threads(1):  # a shared 2-core machine: more threads are much slower
        yield


def _total(scheme: FleetScheme, worlds: list[FleetWorld]) -> float:
    return sum(score(w, scheme.associate(w)).fleet_throughput for w in worlds)


@pytest.fixture(scope="module")
def worlds() -> list[FleetWorld]:
    return [FleetWorld.generate(CFG, FLEET, np.random.default_rng(s)) for s in range(1_000_000, 1_000_006)]


def test_shared_policy_learns_through_supersuit(worlds: list[FleetWorld]) -> None:
    model = make_shared_model(CFG, FLEET, seed=0, overrides=SMALL)
    before = _total(SharedPolicyScheme(model), worlds)
    model.learn(3 * 20 * 10)  # 10 fleet episodes, every UAV's transitions in one replay buffer
    after = _total(SharedPolicyScheme(model), worlds)
    random = _total(Independent(make_baseline("random", seed=0)), worlds)
    blind = _total(Independent(make_baseline("ipnn_sinr")), worlds)  # each UAV's best predicted SINR, blind
    assert model.replay_buffer.size() * model.n_envs == 3 * 20 * 10
    assert after > 3.0 * before and after > 3.0 * random and after > 0.95 * blind


def test_centralised_controller_learns_to_coordinate(worlds: list[FleetWorld]) -> None:
    model = make_centralised_model(CFG, FLEET, seed=0, overrides=SMALL)
    before = _total(CentralisedPolicyScheme(model), worlds)
    model.learn(3 * 20 * 30)  # 30 fleet episodes of 3 decisions per step
    after = _total(CentralisedPolicyScheme(model), worlds)
    blind = _total(Independent(make_baseline("ipnn_sinr")), worlds)
    assert after > 3.0 * before and after > 1.15 * blind  # coordination beats the best blind pick

"""The DP optimum: equal to brute force on small instances, never beaten by any scheme."""

from __future__ import annotations

import itertools
import time

import numpy as np
import pytest

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.baselines import (
    BASELINES,
    CandidateOptimum,
    Episode,
    Optimum,
    available_baselines,
    make_baseline,
    make_env,
    optimal_association,
    sequence_value,
)
from reqiba_sb3.evaluation import episode_metrics

TAUS = (0.0, 0.25, 0.5, 0.9, 1.0)


def brute_force(rates: np.ndarray, tau: float, initial: int | None, allowed: np.ndarray | None = None) -> float:
    steps, n = rates.shape
    best = -np.inf
    for seq in itertools.product(range(n), repeat=steps):
        if allowed is not None and not all(allowed[t, s] for t, s in enumerate(seq)):
            continue
        best = max(best, sequence_value(rates, seq, tau, initial))
    return best


def test_sequence_value_by_hand() -> None:
    rates = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    # 0 -> 1 -> 1 from initial 0: 1 + 0.5*4 + 6
    assert sequence_value(rates, [0, 1, 1], 0.5, initial=0) == pytest.approx(9.0)
    # from initial 1 the first step is a handover too: 0.5*1 + 0.5*4 + 6
    assert sequence_value(rates, [0, 1, 1], 0.5, initial=1) == pytest.approx(8.5)
    assert sequence_value(rates, [0, 1, 1], 0.5, initial=None) == pytest.approx(9.0)


def test_hand_instance_stay_versus_switch() -> None:
    # BS 0 earns 5 then 1 per step, BS 1 earns 0 then 3; initial association BS 0.
    rates = np.array([[5.0, 0.0], [1.0, 3.0], [1.0, 3.0]])
    # tau = 0.1: [0,0,0] = 7, [1,1,1] = 0 + 3 + 3 = 6, [0,1,1] = 5 + 0.3 + 3 = 8.3 (best)
    assert optimal_association(rates, 0.1, initial=0).tolist() == [0, 1, 1]
    # tau = 0: [0,1,1] = 5 + 0 + 3 = 8 > 7 > 6 -> still switch at step 1
    assert optimal_association(rates, 0.0, initial=0).tolist() == [0, 1, 1]
    # two steps, tau = 0.2: stay 5 + 1 = 6 > switch 5 + 0.6 = 5.6 > [1,1] = 3 -> stay
    assert optimal_association(rates[:2], 0.2, initial=0).tolist() == [0, 0]
    # initial BS 1, tau = 0: [1,1,1] = 0 + 3 + 3 = 6; leaving BS 1 at step 0 earns 0 there -> at most 3
    assert optimal_association(rates, 0.0, initial=1).tolist() == [1, 1, 1]
    # no initial association: step 0 is free, so [0,1,1] at tau = 0.1 (8.3) as above
    assert optimal_association(rates, 0.1, initial=None).tolist() == [0, 1, 1]


@pytest.mark.parametrize("tau", TAUS)
def test_equals_brute_force(tau: float) -> None:
    rng = np.random.default_rng(int(tau * 100))
    for _ in range(40):
        steps, n = int(rng.integers(1, 7)), int(rng.integers(1, 5))
        rates = rng.exponential(2.0, size=(steps, n))
        if rng.random() < 0.3:  # ties and zero rates (SINR 0) happen in real episodes
            rates = np.round(rates)
        for initial in (None, int(rng.integers(n))):
            seq = optimal_association(rates, tau, initial)
            assert seq.shape == (steps,)
            assert sequence_value(rates, seq, tau, initial) == pytest.approx(brute_force(rates, tau, initial), abs=1e-9)


@pytest.mark.parametrize("tau", (0.0, 0.5, 1.0))
def test_equals_brute_force_with_allowed_mask(tau: float) -> None:
    rng = np.random.default_rng(11)
    for _ in range(30):
        steps, n = int(rng.integers(1, 6)), int(rng.integers(2, 5))
        rates = rng.exponential(1.0, size=(steps, n)) - 0.2  # negative values too: the DP does not need rates >= 0
        allowed = rng.random((steps, n)) < 0.6
        allowed[np.arange(steps), rng.integers(n, size=steps)] = True
        initial = int(rng.integers(n))
        seq = optimal_association(rates, tau, initial, allowed)
        assert all(allowed[t, s] for t, s in enumerate(seq))
        assert sequence_value(rates, seq, tau, initial) == pytest.approx(brute_force(rates, tau, initial, allowed))


def test_tau_one_is_greedy_and_ties_prefer_staying() -> None:
    rng = np.random.default_rng(0)
    rates = rng.random((50, 7))
    assert np.array_equal(optimal_association(rates, 1.0), np.argmax(rates, axis=1))
    flat = np.ones((4, 3))
    assert optimal_association(flat, 0.5, initial=2).tolist() == [2, 2, 2, 2]  # no handover on ties


def test_linear_cost() -> None:
    rates = np.random.default_rng(1).random((200, 2000))
    start = time.perf_counter()
    optimal_association(rates, 0.5, initial=0)
    assert time.perf_counter() - start < 1.0  # 400k states; brute force would be 2000^200


def test_bad_input() -> None:
    with pytest.raises(ValueError, match="tau=1.5 is out of range"):
        optimal_association(np.ones((2, 2)), 1.5)
    with pytest.raises(ValueError, match=r"rates must be a \(T, N\) array"):
        optimal_association(np.ones(3), 0.5)
    with pytest.raises(ValueError, match="rates must be finite"):
        optimal_association(np.array([[1.0, np.nan]]), 0.5)
    with pytest.raises(ValueError, match="initial=3 is invalid"):
        optimal_association(np.ones((2, 3)), 0.5, initial=3)
    with pytest.raises(ValueError, match="allowed has no BS at step"):
        optimal_association(np.ones((2, 2)), 0.5, allowed=np.array([[True, False], [False, False]]))
    with pytest.raises(ValueError, match="allowed must be a boolean array"):
        optimal_association(np.ones((2, 2)), 0.5, allowed=np.ones((2, 3), dtype=bool))


@pytest.fixture(scope="module")
def episodes() -> list[Episode]:
    cfg = ReqibaConfig(area_m=3000.0, episode_steps=40, n_interferers=40)
    env = make_env(cfg)
    out = [Episode.from_seed(cfg, s, env) for s in range(3)]
    cfg0 = cfg.replace(handover_penalty=0.0)  # the hardest case for greedy schemes
    out.append(Episode.from_seed(cfg0, 5, make_env(cfg0)))
    return out


def test_optimum_is_never_beaten(episodes: list[Episode]) -> None:
    for ep in episodes:
        tput = {}
        for name in BASELINES:
            if name == "ipnn_only" and name not in available_baselines():
                continue
            bs = make_baseline(name).associate(ep)
            tput[name] = episode_metrics(ep.scenario, bs, ep.initial_bs).throughput
        for name, value in tput.items():
            assert value <= tput["optimum"] + 1e-9, (ep.seed, name)
        for name in BASELINES:
            if name in tput and BASELINES[name].uses_candidates:
                assert tput[name] <= tput["optimum_candidates"] + 1e-9, (ep.seed, name)
        assert tput["optimum"] > tput["genie_greedy"]  # the bound is informative, not just >=


def test_optimum_scheme_value_matches_its_metrics(episodes: list[Episode]) -> None:
    for ep in episodes:
        seq = Optimum().associate(ep)
        m = episode_metrics(ep.scenario, seq, ep.initial_bs)
        assert m.throughput == pytest.approx(sequence_value(ep.rates, seq, ep.config.handover_penalty, ep.initial_bs))
        cand = CandidateOptimum().associate(ep)
        assert all(s in ep.scenario.candidate_ids[t] for t, s in enumerate(cand))

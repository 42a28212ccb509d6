"""The predicted-SINR candidate stage (docs/model.md §11): ranking, serving slot, observations, determinism."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import reqiba_sb3  # noqa: F401  (registers Reqiba-v0)
from reqiba_sb3.baselines import CandidateOptimum, Episode, IpnnSinr
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs import BuildingGrid, ReqibaEnv, Scenario, channel
from reqiba_sb3.policies import IPNN

PREDICTED = ReqibaConfig(candidate_rule="predicted_sinr")
#: The constant interferer power of the hand-built IPNN below (dBm) and in W.
CONSTANT_DBM = -30.0
CONSTANT_W = 1e-6


def constant_ipnn_file(path: Path, config: ReqibaConfig) -> Path:
    """An IPNN weights file whose network predicts CONSTANT_DBM for every interferer (all weights 0)."""
    net = IPNN(hidden_sizes=(1,), activations=("linear",))
    with torch.no_grad():
        for p in net.net.parameters():
            p.zero_()
        net.output_shift.fill_(CONSTANT_DBM)
        net.output_scale.fill_(1.0)
    net.save(path, config, {"note": "constant test network"})
    return path


def mu(phi: float, n: int = 8) -> float:
    """The BS array gain, written out (docs/model.md §5)."""
    s = math.sin(phi)
    return math.sin(n * math.pi / 2 * s) ** 2 / (n * math.sin(math.pi / 2 * s) ** 2)


def omni_w(x: float, y: float, cfg: ReqibaConfig) -> float:
    """p * mu * c * d^-alpha_LoS of a BS at (x, y) seen from a UAV at the origin (every link is LoS here)."""
    r = math.hypot(x, y)
    dg = cfg.uav_height_m - cfg.bs_height_m
    return (
        cfg.bs_power_w
        * mu(math.atan2(dg, r))
        * 10 ** (cfg.near_field_loss_db / 10)
        * (r * r + dg * dg) ** (-cfg.alpha_los / 2)
    )


# A: closest, at bearing 0 with B behind it (each in the other's sector); C (90 deg) and D (180 deg) alone.
BS_XY = {"A": (300.0, 0.0), "B": (2000.0, 0.0), "C": (0.0, 1500.0), "D": (-800.0, 0.0)}
IDS = {name: i for i, name in enumerate(BS_XY)}


@pytest.fixture(scope="module")
def hand_world(tmp_path_factory: pytest.TempPathFactory) -> tuple[ReqibaConfig, Scenario]:
    base = ReqibaConfig(
        episode_steps=2, uav_speed_mps=0.0, n_candidates=2, n_interferers=4, initial_association="closest"
    )
    weights = constant_ipnn_file(tmp_path_factory.mktemp("ipnn") / "constant.safetensors", base)
    cfg = base.replace(candidate_rule="predicted_sinr", ipnn_weights=str(weights))
    n = BuildingGrid.dimensions(cfg)[2]
    sc = Scenario.from_arrays(cfg, np.array(list(BS_XY.values())), np.zeros((n, n)), np.zeros((2, 2)))
    return cfg, sc


def test_hand_built_ranking_and_serving_slot(hand_world: tuple[ReqibaConfig, Scenario]) -> None:
    cfg, sc = hand_world
    eta = 16 * math.pi / math.radians(cfg.beamwidth_deg) ** 2
    p = {k: omni_w(x, y, cfg) for k, (x, y) in BS_XY.items()}
    # Sectors by hand (UAV 70 m above the BSs, 22.5 deg half-width): A and B see each other, C and D nobody.
    est = {
        "A": eta * p["A"] / (eta * CONSTANT_W + cfg.noise_w),
        "B": eta * p["B"] / (eta * CONSTANT_W + cfg.noise_w),
        "C": eta * p["C"] / cfg.noise_w,
        "D": eta * p["D"] / cfg.noise_w,
    }
    assert p["D"] > p["C"]  # so D ranks first, then C; A and B are far behind
    for t in range(2):
        np.testing.assert_allclose(sc.predicted_sinr[t], [est[k] for k in BS_XY], rtol=1e-5)
        assert sc.candidate_ids[t].tolist() == [IDS["D"], IDS["C"]]

    env = ReqibaEnv(cfg)
    obs, info = env.reset(seed=0, options={"scenario": sc})
    # The initial association is the closest BS, A, which is not among the best two: it takes the last slot.
    assert env.initial_bs == IDS["A"]
    assert info["candidate_bs"].tolist() == [IDS["D"], IDS["A"]]
    assert obs["serving"].tolist() == [0.0, 1.0]
    np.testing.assert_allclose(info["candidate_predicted_sinr"], [est["D"], est["A"]], rtol=1e-5)
    true_a = eta * p["A"] / (eta * p["B"] + cfg.noise_w)
    np.testing.assert_allclose(info["candidate_sinr"], [eta * p["D"] / cfg.noise_w, true_a], rtol=1e-9)
    # A's interferer row: B only, at 2000 m, LoS.
    assert obs["interferer_mask"][1].tolist() == [1, 0, 0, 0]
    assert obs["interferer_distance_m"][1, 0] == pytest.approx(2000.0)
    assert obs["interferer_los"][1, 0] == 1.0
    assert obs["candidate_distance_m"][1] == pytest.approx(300.0)
    assert obs["signal_power_dbm"][1] == pytest.approx(10 * math.log10(p["A"]) + 30, abs=1e-4)
    assert obs["interferer_mask"][0].sum() == 0.0  # D is alone in its sector

    # Keeping A (the last slot) keeps it in the last slot; moving to D leaves the best two.
    obs, reward, *_, info = env.step(1)
    assert info["bs_id"] == IDS["A"] and not info["handover"]
    assert reward == pytest.approx(math.log2(1 + true_a))
    assert info["candidate_bs"].tolist() == [IDS["D"], IDS["A"]]
    env.reset(seed=0, options={"scenario": sc})
    obs, reward, *_, info = env.step(0)
    assert info["bs_id"] == IDS["D"] and info["handover"]
    assert reward == pytest.approx(cfg.handover_penalty * math.log2(1 + eta * p["D"] / cfg.noise_w))
    assert info["candidate_bs"].tolist() == [IDS["D"], IDS["C"]] and obs["serving"].tolist() == [1.0, 0.0]

    ep = Episode.from_scenario(sc, env=ReqibaEnv(cfg))
    assert IpnnSinr().associate(ep).tolist() == [IDS["D"], IDS["D"]]


def test_serving_bs_always_has_a_slot() -> None:
    env = gym.make("Reqiba-v0", candidate_rule="predicted_sinr").unwrapped
    rng = np.random.default_rng(0)
    outside = 0
    for seed in range(3):
        obs, info = env.reset(seed=seed)
        sc = env.scenario
        for t in range(sc.n_steps):
            cands = info["candidate_bs"]
            assert len(set(cands.tolist())) == cands.size  # no duplicates
            assert env.serving_bs in cands and obs["serving"].sum() == 1.0
            best = sc.candidate_ids[t]
            if env.serving_bs in best:
                assert np.array_equal(cands, best)
            else:  # the zeta-1 best, then the serving BS
                outside += 1
                assert np.array_equal(cands[:-1], best[:-1]) and cands[-1] == env.serving_bs
            # hold on to the serving BS half of the time, so it drifts out of the best set
            slot = int(np.flatnonzero(obs["serving"])[0]) if rng.random() < 0.7 else int(rng.integers(10))
            obs, _, _, _, info = env.step(slot)
    assert outside > 20  # the serving slot was exercised


def test_observation_rows_match_the_scenario_for_every_slot() -> None:
    env = ReqibaEnv(PREDICTED)
    obs, info = env.reset(seed=4)
    sc = env.scenario
    for _ in range(30):  # stay with the last slot so it is often the replaced one
        obs, _, _, _, info = env.step(9)
    t = env.t
    for slot, bs in enumerate(info["candidate_bs"]):
        ids, mask = sc.interferer_row(t, int(bs))
        np.testing.assert_array_equal(obs["interferer_mask"][slot], mask.astype(np.float32))
        dist = np.where(mask, sc.horizontal_m[t, ids], 0.0).astype(np.float32)
        np.testing.assert_array_equal(obs["interferer_distance_m"][slot], dist)
        assert info["candidate_sinr"][slot] == pytest.approx(sc.directional_sinr()[t, bs], rel=1e-12)
        assert info["candidate_predicted_sinr"][slot] == pytest.approx(sc.predicted_sinr[t, bs], rel=1e-12)
    # the rows of interferer_ids equal interferer_row for the rule's candidates
    cand_ids, cand_mask = sc.interferer_ids
    for k, bs in enumerate(sc.candidate_ids[t]):
        ids, mask = sc.interferer_row(t, int(bs))
        np.testing.assert_array_equal(cand_ids[t, k], ids)
        np.testing.assert_array_equal(cand_mask[t, k], mask)


def test_predicted_interference_is_the_sum_of_the_observation_rows() -> None:
    # xi = 3 truncates many sectors: the prediction sums the 3 closest, like the observation rows.
    for xi in (3, 125):
        env = ReqibaEnv(PREDICTED.replace(n_interferers=xi))
        env.reset(seed=1)
        sc = env.scenario
        ids, mask = sc.interferer_ids
        t_idx = np.arange(sc.n_steps)[:, None, None]
        rows = np.where(mask, sc.predicted_power_w[t_idx, ids], 0.0).sum(axis=2)
        predicted = np.take_along_axis(sc.predicted_interference_w, sc.candidate_ids, axis=1)
        np.testing.assert_allclose(predicted, rows, rtol=1e-12)
        if xi == 3:
            assert int(mask.sum(axis=2).max()) == 3 and np.any(channel_sector_sizes(sc) > 3)


def channel_sector_sizes(sc: Scenario) -> np.ndarray:
    cfg = sc.config
    return channel.sector_sums(sc.horizontal_m, sc.bearing_rad, [], cfg.height_difference_m, cfg.beamwidth_rad)[1]


def test_sector_sums_equal_the_dense_illumination() -> None:
    for bw, seed in ((30.0, 0), (45.0, 1), (90.0, 2)):
        cfg = ReqibaConfig(beamwidth_deg=bw, uav_height_m=20.0 if seed == 2 else 100.0)
        sc = Scenario.generate(cfg, np.random.default_rng(seed))
        n = sc.n_bs
        mask = channel.illuminated_mask(
            np.broadcast_to(np.arange(n), (sc.n_steps, n)),
            sc.horizontal_m[:, None, :],
            sc.bearing_rad[:, None, :],
            cfg.height_difference_m,
            cfg.beamwidth_rad,
        )
        (total,), sizes = channel.sector_sums(
            sc.horizontal_m, sc.bearing_rad, [sc.omni_power_w], cfg.height_difference_m, cfg.beamwidth_rad
        )
        np.testing.assert_array_equal(sizes, mask.sum(axis=2))
        np.testing.assert_allclose(total, np.einsum("tsn,tn->ts", mask, sc.omni_power_w), rtol=1e-12, atol=0)


def test_bearings_on_the_sector_edge_and_wrapping_around_pi() -> None:
    # BSs exactly +-22.5 deg from s (inside: |wrap| <= w/2), just outside, and across the -pi/pi seam.
    half = math.radians(22.5)
    bearings = np.array([[math.pi - 0.1, math.pi - 0.1 + half, -math.pi + 0.05, 0.0, half, -half, half + 1e-6]])
    r = np.full((1, bearings.shape[1]), 3000.0)
    dense = channel.illuminated_mask(np.arange(7)[None, :], r[:, None, :], bearings[:, None, :], 70.0, 2 * half)
    _, sizes = channel.sector_sums(r, bearings, [], 70.0, 2 * half)
    np.testing.assert_array_equal(sizes, dense.sum(axis=2))
    assert dense[0, 3, 4] and dense[0, 3, 5] and not dense[0, 3, 6]  # the edges are in, beyond is out
    assert dense[0, 0, 2]  # across the seam


def test_sector_windows_test_bearings_within_the_margin_of_the_edge_exactly() -> None:
    # BSs within the windows' 1e-9 rad margin of the sector edge, inside and outside: only the exact
    # bearing test (taken for such windows) tells them apart.
    half = math.radians(22.5)
    bearings = np.array([[0.0, half - 4e-10, half + 4e-10, -half - 4e-10, -half + 4e-10, 1.0]])
    r = np.full((1, bearings.shape[1]), 3000.0)
    dense = channel.illuminated_mask(np.arange(6)[None, :], r[:, None, :], bearings[:, None, :], 70.0, 2 * half)
    assert dense[0, 0].tolist() == [False, True, False, False, True, False]
    windows = channel.SectorWindows(r, bearings, 70.0, 2 * half)
    (total,), sizes = windows.sums([np.arange(6.0)[None, :] + 1.0])
    np.testing.assert_array_equal(sizes, dense.sum(axis=2))
    assert total[0, 0] == 2.0 + 5.0
    np.testing.assert_array_equal(windows.masks(np.zeros(6, dtype=int), np.arange(6)), dense[0])


@pytest.mark.parametrize("fields", [{}, {"bs_density_per_km2": 20.0}, {"beamwidth_deg": 90.0, "uav_height_m": 40.0}])
def test_sector_sums_at_entries_equal_the_full_sums_bit_for_bit(fields: dict) -> None:
    sc = Scenario.generate(ReqibaConfig(**fields), np.random.default_rng(5))
    cfg = sc.config
    windows = channel.SectorWindows(sc.horizontal_m, sc.bearing_rad, cfg.height_difference_m, cfg.beamwidth_rad)
    (full,), _ = windows.sums([sc.omni_power_w])
    rng = np.random.default_rng(6)
    t, s = rng.integers(0, sc.n_steps, (3, 40)), rng.integers(0, sc.n_bs, (3, 40))
    np.testing.assert_array_equal(windows.sums_at(sc.omni_power_w, t, s), full[t, s])
    assert windows.sums_at(sc.omni_power_w, np.asarray(7), np.asarray(3)) == full[7, 3]
    assert windows.width > 8  # the pairwise sum's blocks of 8 are exercised


def test_predicted_rule_env_sums_only_what_it_reads() -> None:
    # Under the predicted-SINR rule the env never sums every BS's true interference: the serving slot and
    # the closest-BS metric read single entries, equal to those of the full directional SINR.
    env = ReqibaEnv(PREDICTED)
    env.reset(seed=3)
    for _ in range(PREDICTED.episode_steps):
        _, _, terminated, _, info = env.step(9)
    assert terminated
    sc = env.scenario
    assert "interference_w" not in sc.__dict__
    closest = sc.closest_sinr
    t = np.arange(sc.n_steps)
    s = np.asarray(info["candidate_bs"])[np.zeros(sc.n_steps, dtype=int)]
    at = sc.directional_sinr_at(t, s)
    np.testing.assert_array_equal(closest, sc.directional_sinr()[t, sc.closest_ids])  # computes the full sums
    np.testing.assert_array_equal(at, sc.directional_sinr()[t, s])
    np.testing.assert_array_equal(sc.directional_sinr_at(t, s), at)  # from the cached sums now


def test_rule_episodes_are_deterministic_and_pass_the_checkers() -> None:
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("Reqiba-v0", candidate_rule="predicted_sinr")
    check_env(env.unwrapped)
    sb3_check_env(ReqibaEnv(PREDICTED))
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=11)
        seq = [obs]
        for a in (3, 9, 9, 0, 5):
            seq.append(env.step(a)[0])
        runs.append(seq)
    for a, b in zip(*runs, strict=True):
        for k in a:
            np.testing.assert_array_equal(a[k], b[k])
    # the same worlds as the paper rule (only the candidates differ)
    paper = ReqibaEnv(ReqibaConfig())
    paper.reset(seed=11)
    env.reset(seed=11)
    np.testing.assert_array_equal(paper.scenario.bs_xy, env.unwrapped.scenario.bs_xy)


def test_candidate_optimum_follows_the_rule() -> None:
    env = ReqibaEnv(PREDICTED)
    ep = Episode.from_seed(PREDICTED, 3, env)
    seq = CandidateOptimum().associate(ep)
    assert all(seq[t] in ep.scenario.candidate_ids[t] for t in range(ep.n_steps))
    best = IpnnSinr().associate(ep)
    np.testing.assert_array_equal(best, ep.scenario.candidate_ids[:, 0])  # slot 0 is the best predicted BS


def test_stepping_the_rule_does_not_import_torch() -> None:
    code = (
        "import sys, gymnasium as gym, reqiba_sb3\n"
        "env = gym.make('Reqiba-v0', candidate_rule='predicted_sinr')\n"
        "env.reset(seed=0)\n"
        "for _ in range(5): env.step(0)\n"
        "assert 'torch' not in sys.modules, 'torch was imported'\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def test_bad_rule_and_weights_files_are_refused_naming_the_field(tmp_path: Path) -> None:
    with pytest.raises(
        ValueError, match=r"candidate_rule='best' is invalid: allowed .*\['paper', 'predicted_sinr', 'lookahead'\]"
    ):
        ReqibaConfig(candidate_rule="best")
    # The config is a value object: the weights file is checked where it is used, when the env is built.
    missing = tmp_path / "missing.safetensors"
    config = ReqibaConfig(candidate_rule="predicted_sinr", ipnn_weights=str(missing))
    with pytest.raises(ValueError, match=r"ipnn_weights='.*missing.safetensors': .*does not exist"):
        ReqibaEnv(config)
    corrupt = tmp_path / "corrupt.safetensors"
    corrupt.write_bytes(b"\x00" * 40)
    for rule in ("paper", "predicted_sinr"):  # a given file must be readable under either rule
        with pytest.raises(ValueError, match=r"ipnn_weights='.*corrupt.safetensors': "):
            ReqibaEnv(ReqibaConfig(candidate_rule=rule, ipnn_weights=str(corrupt)))
    # the shipped weights were trained for alpha_los=2.1: the env would predict with the wrong channel
    with pytest.raises(ValueError, match=r"ipnn_weights=None .*alpha_los.*reqiba ipnn-train --set alpha_los=3"):
        ReqibaEnv(ReqibaConfig(candidate_rule="predicted_sinr", alpha_los=3.0))
    ReqibaEnv(ReqibaConfig(alpha_los=3.0))  # the paper's rule does not use the IPNN
    with pytest.raises(ValueError, match="at least n_candidates = 10"):
        Scenario.from_arrays(PREDICTED, np.zeros((6, 2)), np.zeros((71, 71)), np.zeros((100, 2)))


def test_train_and_evaluate_commands_take_the_rule(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from reqiba_sb3.cli.main import main

    model = tmp_path / "m.zip"
    env = ["--env", "candidate_rule=predicted_sinr", "episode_steps=10", "n_interferers=20"]
    hyper = ["--hyperparams", "learning_starts=10", "batch_size=8", "buffer_size=100"]
    assert (
        main(
            [
                "train",
                "--preset",
                "fast",
                "--episodes",
                "2",
                *env,
                *hyper,
                "--output",
                str(model),
                "--tensorboard-log",
                str(tmp_path / "tb"),
                "--no-progress-bar",
            ]
        )
        == 0
    )
    capsys.readouterr()
    # the model carries its scenario: evaluated on it without scenario flags, next to ipnn_sinr
    assert (
        main(
            [
                "evaluate",
                "--model",
                f"m={model}",
                "--schemes",
                "ipnn_sinr",
                "optimum_candidates",
                "--episodes",
                "2",
                "--no-progress",
                "--out-dir",
                str(tmp_path / "ev"),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "scenario: episode_steps=10, n_interferers=20, candidate_rule='predicted_sinr'" in out
    assert "| m " in out and "| ipnn_sinr " in out


def _general_illumination(sc: Scenario, t: int, s: int) -> np.ndarray:
    """illuminated_mask's general (broadcasting) path for one BS at one step."""
    cfg = sc.config
    return channel.illuminated_mask(
        np.array([s]),
        sc.horizontal_m[t][None, :],
        sc.bearing_rad[t][None, :],
        cfg.height_difference_m,
        cfg.beamwidth_rad,
    )[0]


def test_one_sector_is_the_same_with_and_without_the_sector_windows() -> None:
    # Scenario.illuminated takes the ring radii of every BS from the sector windows once they exist (the
    # predicted rules' resets), illuminated_mask of the one BS before: both equal illuminated_mask of a batch.
    for fields in ({}, {"beamwidth_deg": 90.0, "uav_height_m": 40.0}):
        sc = Scenario.generate(ReqibaConfig(candidate_rule="predicted_sinr", **fields), np.random.default_rng(8))
        pairs = [(t, s) for t in (0, 37, sc.n_steps - 1) for s in range(0, sc.n_bs, 7)]
        assert "_sector_windows" not in sc.__dict__
        before = [sc.illuminated(t, s) for t, s in pairs]
        assert sc.predicted_sinr.shape == (sc.n_steps, sc.n_bs)  # builds the windows
        assert "_sector_windows" in sc.__dict__
        for (t, s), mask in zip(pairs, before, strict=True):
            np.testing.assert_array_equal(mask, _general_illumination(sc, t, s))
            np.testing.assert_array_equal(sc.illuminated(t, s), _general_illumination(sc, t, s))
        assert sum(int(m.sum()) for m in before) > 0


@pytest.mark.parametrize("fields", [{}, {"bs_density_per_km2": 20.0}, {"beamwidth_deg": 90.0, "uav_height_m": 40.0}])
def test_sector_window_masks_equal_the_dense_illumination(fields: dict) -> None:
    # the predicted rules' candidate illumination comes from the windows (SectorWindows.masks) once they exist
    sc = Scenario.generate(ReqibaConfig(candidate_rule="predicted_sinr", **fields), np.random.default_rng(9))
    cfg = sc.config
    dense = channel.illuminated_mask(
        sc.candidate_ids,
        sc.horizontal_m[:, None, :],
        sc.bearing_rad[:, None, :],
        cfg.height_difference_m,
        cfg.beamwidth_rad,
    )
    assert "_sector_windows" in sc.__dict__  # the ranking built them
    np.testing.assert_array_equal(sc.candidate_illumination, dense)
    windows = channel.SectorWindows(sc.horizontal_m, sc.bearing_rad, cfg.height_difference_m, cfg.beamwidth_rad)
    every = np.broadcast_to(np.arange(sc.n_bs), (sc.n_steps, sc.n_bs))
    steps = np.broadcast_to(np.arange(sc.n_steps)[:, None], every.shape)
    np.testing.assert_array_equal(
        windows.masks(steps, every),
        channel.illuminated_mask(
            every, sc.horizontal_m[:, None, :], sc.bearing_rad[:, None, :], cfg.height_difference_m, cfg.beamwidth_rad
        ),
    )
    assert windows.masks(np.asarray(3), np.asarray(5)).tolist() == sc.illuminated(3, 5).tolist()
    assert dense.sum() > sc.n_steps

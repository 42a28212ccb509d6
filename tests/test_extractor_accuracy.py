"""Aggregate interference of the shipped IPNN inside the extractor versus the true channel."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch

from reqiba_sb3.envs import channel  # importing reqiba_sb3 registers Reqiba-v0
from reqiba_sb3.policies import ReqibaExtractor

HEIGHTS_M = (20.0, 50.0, 100.0, 150.0, 200.0)
EPISODES_PER_HEIGHT = 2


def _episode(env: gym.Env, seed: int) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """All T decision observations of one episode (random actions), with the true interference
    of each (step, candidate): summed over the listed interferers, and over the whole sector (W)."""
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    steps = [obs]
    for _ in range(env.unwrapped.config.episode_steps - 1):
        obs, *_ = env.step(int(rng.integers(env.action_space.n)))
        steps.append(obs)
    sc = env.unwrapped.scenario
    ids, mask = sc.interferer_ids
    t = np.arange(sc.n_steps)[:, None, None]
    batch = {k: np.stack([o[k] for o in steps]) for k in steps[0]}
    # The observation is the scenario's interferer list (guards the indexing of the truth below).
    np.testing.assert_allclose(batch["interferer_distance_m"], np.where(mask, sc.horizontal_m[t, ids], 0), rtol=1e-6)
    listed = np.where(mask, sc.omni_power_w[t, ids], 0.0).sum(axis=-1)
    return batch, listed, np.asarray(sc.candidate_interference_w)


def test_aggregate_interference_matches_the_true_sum() -> None:
    errors: dict[float, np.ndarray] = {}
    errors_full: list[np.ndarray] = []
    empty_checked = 0
    for h in HEIGHTS_M:
        env = gym.make("Reqiba-v0", uav_height_m=h)
        ext = ReqibaExtractor(env.observation_space)
        per_height = []
        for k in range(EPISODES_PER_HEIGHT):
            batch, listed_w, full_w = _episode(env, seed=1000 * k + int(h))
            pred_dbm = ext.interference_dbm({key: torch.as_tensor(v) for key, v in batch.items()}).double().numpy()
            real = listed_w > 0
            empty_checked += int(np.sum(~real))
            assert np.all(pred_dbm[~real] == -150.0)
            per_height.append(pred_dbm[real] - channel.to_dbm(listed_w[real]))
            errors_full.append(pred_dbm[real] - channel.to_dbm(full_w[real]))
        errors[h] = np.concatenate(per_height)
    err = np.abs(np.concatenate(list(errors.values())))
    full = np.abs(np.concatenate(errors_full))
    median, p90 = np.median(err), np.percentile(err, 90)
    lines = [
        f"\naggregate i_zeta error over {err.size} (step, candidate) pairs: median {median:.3f} dB, p90 {p90:.3f} dB"
    ]
    lines += [f"  vs the full sector sum: median {np.median(full):.3f} dB, p90 {np.percentile(full, 90):.3f} dB"]
    lines += [
        f"  h={h:g} m: median {np.median(np.abs(e)):.3f} dB, p90 {np.percentile(np.abs(e), 90):.3f} dB, "
        f"p99 {np.percentile(np.abs(e), 99):.3f} dB, max {np.max(np.abs(e)):.2f} dB, bias {np.mean(e):+.3f} dB "
        f"(n={e.size})"
        for h, e in errors.items()
    ]
    print("\n".join(lines) + f"\n  empty rows checked: {empty_checked}")
    assert err.size >= 1000
    assert median <= 0.5
    assert p90 <= 1.0
    for e in errors.values():  # target (docs/ipnn.md): p90 <= 1 dB at 20 m; the shipped IPNN meets it at every height
        assert np.median(np.abs(e)) <= 0.5
        assert np.percentile(np.abs(e), 90) <= 1.0
    assert np.percentile(np.abs(errors[20.0]), 90) <= 1.0

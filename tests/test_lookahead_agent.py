"""The learned look-ahead agent (docs/lookahead.md): its extractor features, the ``lookahead`` preset (scenario
fields + hyperparameters, overridden by flags), its zoo file, save/load, and a CI-sized learning test on
fixed seeds where it beats ``ipnn_sinr``."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

from reqiba_sb3.baselines import Episode, IpnnSinr, make_env
from reqiba_sb3.cli.main import build_parser
from reqiba_sb3.cli.main import main as reqiba_main
from reqiba_sb3.cli.train import resolve
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.config.variants import learned_label, learned_scheme
from reqiba_sb3.envs import EPISODE_INFO_KEY, ReqibaEnv
from reqiba_sb3.envs.lookahead import plan_values
from reqiba_sb3.envs.observations import LOOKAHEAD_KEY
from reqiba_sb3.evaluation import episode_metrics, scheme_label
from reqiba_sb3.model_files import load_model
from reqiba_sb3.policies import ReqibaExtractor
from reqiba_sb3.policies.frozen_stage import FROZEN_KEYS
from reqiba_sb3.policies.lookahead_features import RATE_SCALE
from reqiba_sb3.training import save_model, train
from reqiba_sb3.training.presets import preset_scenario

CONFIG = ReqibaConfig(episode_steps=20, area_m=3000.0, lookahead_steps=5, candidate_rule="lookahead")


def batch(env: ReqibaEnv, seed: int, steps: int) -> dict[str, torch.Tensor]:
    obs, _ = env.reset(seed=seed)
    rows = [obs]
    for t in range(steps - 1):
        obs, *_ = env.step(t % env.config.n_candidates)
        rows.append(obs)
    return {k: torch.as_tensor(np.stack([r[k] for r in rows])) for k in rows[0]}


@pytest.mark.parametrize("interference", ["ipnn", "none", "raw"])
def test_the_features_are_the_papers_then_the_lookahead_part(interference: str) -> None:
    env = ReqibaEnv(CONFIG)
    obs = batch(env, 3, CONFIG.episode_steps)
    plain_space = gym.spaces.Dict({k: s for k, s in env.observation_space.spaces.items() if k != LOOKAHEAD_KEY})
    plain = ReqibaExtractor(plain_space, interference=interference)
    ahead = ReqibaExtractor(env.observation_space, interference=interference, config=CONFIG.to_dict())
    zeta, k = CONFIG.n_candidates, CONFIG.lookahead_steps
    assert ahead.features_dim == plain.features_dim + zeta * k + 2 * zeta
    assert LOOKAHEAD_KEY in ahead.used_keys and LOOKAHEAD_KEY not in plain.used_keys
    with torch.no_grad():
        f_plain = plain({key: v for key, v in obs.items() if key != LOOKAHEAD_KEY})
        f = ahead(obs)
    torch.testing.assert_close(f[:, : plain.features_dim], f_plain, rtol=0, atol=0)  # the paper's, bit for bit
    rates = obs[LOOKAHEAD_KEY].double().numpy()
    serving = obs["serving"].numpy().argmax(axis=1)
    values = plan_values(rates.transpose(0, 2, 1), CONFIG.handover_penalty).for_serving(serving)
    tail = f[:, plain.features_dim :].double().numpy()
    np.testing.assert_allclose(tail[:, : zeta * k], rates.reshape(len(rates), -1) / RATE_SCALE, rtol=1e-6)
    np.testing.assert_allclose(tail[:, zeta * k : zeta * k + zeta], values / (k * RATE_SCALE), rtol=1e-5)
    np.testing.assert_allclose(
        tail[:, zeta * k + zeta :], (values - values.max(axis=1, keepdims=True)) / RATE_SCALE, atol=1e-5
    )
    if interference == "raw":  # the compact form keeps the look-ahead columns
        values_c, columns = ahead.compact_features(obs)
        torch.testing.assert_close(f[:, columns], values_c)
        dropped = torch.ones(ahead.features_dim, dtype=torch.bool)
        dropped[columns] = False
        assert torch.all(f[:, dropped] == 0)


def test_the_plan_penalty_comes_from_the_config_once() -> None:
    space = ReqibaEnv(CONFIG).observation_space
    assert ReqibaExtractor(space, interference="none").handover_penalty == 0.5  # the paper's Table I
    cfg = CONFIG.replace(handover_penalty=0.2).to_dict()
    assert ReqibaExtractor(space, interference="none", config=cfg).handover_penalty == 0.2
    assert ReqibaExtractor(space, interference="none", handover_penalty=0.7).handover_penalty == 0.7
    with pytest.raises(ValueError, match=r"handover_penalty=0.7 conflicts with config handover_penalty=0.2"):
        ReqibaExtractor(space, interference="none", config=cfg, handover_penalty=0.7)
    bad = gym.spaces.Dict({**space.spaces, LOOKAHEAD_KEY: gym.spaces.Box(0, 1, (3, 5))})
    with pytest.raises(ValueError, match=r"'candidate_lookahead_rate'\] has shape \(3, 5\), expected \(10, K\)"):
        ReqibaExtractor(bad, interference="none")


# ---------------------------------------------------------------------- preset, CLI, zoo, names
def test_the_lookahead_preset_carries_scenario_fields_and_flags_override_them(tmp_path: Path) -> None:
    assert preset_scenario("lookahead") == {"lookahead_steps": 8, "candidate_rule": "lookahead"}
    assert preset_scenario("paper") == {} and preset_scenario("fast") == {}
    parser = build_parser(["train"])
    settings = resolve(parser.parse_args(["train", "--preset", "lookahead"]))
    assert settings["preset_name"] == "lookahead"
    assert settings["config"].lookahead_steps == 8 and settings["config"].candidate_rule == "lookahead"
    settings = resolve(parser.parse_args(["train", "--preset", "lookahead", "--env", "lookahead_steps=4"]))
    assert settings["config"].lookahead_steps == 4 and settings["config"].candidate_rule == "lookahead"
    file = tmp_path / "train.yml"
    file.write_text("preset: lookahead\nenv:\n  lookahead_steps: 3\n  uav_height_m: 20\n")
    settings = resolve(parser.parse_args(["train", "--config", str(file), "--uav-height-m", "50"]))
    assert (settings["config"].lookahead_steps, settings["config"].uav_height_m) == (3, 50.0)
    assert resolve(parser.parse_args(["train", "--preset", "fast"]))["config"] == ReqibaConfig()


def test_the_agent_has_one_name() -> None:
    assert learned_scheme("ipnn", "lookahead") == "ddqn_ipnn_lookahead"
    assert learned_label("ipnn", "lookahead") == "REQIBA (look-ahead)"
    assert scheme_label("ddqn_ipnn_lookahead") == "REQIBA (look-ahead)"
    assert scheme_label("optimum_candidates_lookahead") == "Optimum (look-ahead candidates)"


# ---------------------------------------------------------------------- learning
HELD_OUT = range(50_000, 50_010)


def test_short_training_beats_ipnn_sinr_on_held_out_seeds(tmp_path: Path) -> None:
    """CI-sized: 25 episodes of the look-ahead preset's scenario (Table I, 100 m) with small batches. Held out
    (10 episodes), the greedy agent's throughput beats ipnn_sinr's with fewer handovers; the saved model
    loads and plays the same actions."""
    config = ReqibaConfig(**preset_scenario("lookahead"))
    result = train(
        config,
        episodes=25,
        preset_name="lookahead",
        seed=0,
        overrides={"learning_starts": 500, "batch_size": 64, "train_freq": 2, "exploration_decay": 0.85},
    )
    env = make_env(config)
    totals = np.zeros((2, 2))
    for seed in HELD_OUT:
        ep = Episode.from_seed(config, seed, env)
        obs, _ = ep.reset()
        done = False
        while not done:
            action, _ = result.model.predict(obs, deterministic=True)
            obs, _, done, _, info = env.step(action)
        summary = info[EPISODE_INFO_KEY]
        totals[0] += (summary["throughput"], summary["handovers"])
        greedy = episode_metrics(ep.scenario, IpnnSinr().associate(ep), ep.initial_bs, config.handover_penalty)
        totals[1] += (greedy.throughput, greedy.handovers)
    (agent, agent_ho), (greedy, greedy_ho) = totals
    assert agent > 1.01 * greedy, (agent, greedy)
    assert agent_ho < greedy_ho, (agent_ho, greedy_ho)
    path = save_model(result.model, tmp_path / "lookahead.zip")
    loaded = load_model(path)
    obs, _ = Episode.from_seed(config, HELD_OUT[0], env).reset()
    for _ in range(20):
        a, _ = result.model.predict(obs, deterministic=True)
        b, _ = loaded.predict(obs, deterministic=True)
        assert a == b
        obs, *_ = env.step(a)
    assert set(FROZEN_KEYS).isdisjoint(result.model.replay_buffer.observations)  # i_zeta cached, not the matrices
    assert LOOKAHEAD_KEY in result.model.replay_buffer.observations
    # reqiba evaluate plays it on its own (look-ahead) scenario beside the planner
    out = tmp_path / "eval"
    args = ["evaluate", "--model", f"agent={path}", "--schemes", "lookahead_planner", "ipnn_sinr"]
    assert reqiba_main([*args, "--episodes", "2", "--no-progress", "--out-dir", str(out)]) == 0
    summary = (out / "summary.csv").read_text()
    assert all(name in summary for name in ("agent", "lookahead_planner", "ipnn_sinr"))

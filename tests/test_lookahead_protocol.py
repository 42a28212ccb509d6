"""The look-ahead reads the world through a Protocol (so ``envs/lookahead.py`` imports no scenario, not even
for type checking: ``tests/test_import_layers.py`` finds no circle, type-only imports included), and the
Scenario has every member the look-ahead reads."""

from __future__ import annotations

import numpy as np

from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs import Scenario
from reqiba_sb3.envs.lookahead import LookaheadWorld, PointWorld


def protocol_members(protocol: type) -> set[str]:
    return {n for n in vars(protocol) if not n.startswith("_")}


def test_the_scenario_has_what_the_lookahead_reads() -> None:
    cfg = ReqibaConfig(episode_steps=10, area_m=3000.0, lookahead_steps=4, candidate_rule="lookahead")
    sc = Scenario.generate(cfg, np.random.default_rng(0))
    assert protocol_members(LookaheadWorld) == {
        "config", "trajectory", "headings", "n_steps", "n_bs", "predicted_sinr", "at_points"
    }  # fmt: skip
    for name in protocol_members(LookaheadWorld):
        assert hasattr(sc, name), name
    world = sc.at_points(sc.trajectory[:3] + 1.0)
    for name in protocol_members(PointWorld):
        assert np.shape(getattr(world, name)) == (3, sc.n_bs), name

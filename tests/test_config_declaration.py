"""ReqibaConfig's fields, each declared once with its rule, and the candidate rule as one value.

``to_dict()`` must give exactly the JSON it gave when the rules were a separate table: the sweeps' point
files are named by a hash over it. The expected texts below were printed by that earlier code.
"""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any

import pytest

from reqiba_sb3.config import CANDIDATE_RULES, FIELD_CHOICES, CandidateRule, ReqibaConfig, field_defaults
from reqiba_sb3.config.field_rules import RULE_KEY, Choice, Number, rule_of
from reqiba_sb3.config.variants import learned_label, learned_scheme, parse_learned_scheme
from reqiba_sb3.envs.candidates import needed_base_stations
from reqiba_sb3.evaluation.schemes import baseline_scheme, scheme_label

#: ``json.dumps(ReqibaConfig().to_dict())`` before the fields carried their rules.
DEFAULT_JSON = (
    '{"area_m": 5000.0, "carrier_hz": 2000000000.0, "building_density_per_km2": 300.0, "building_coverage": 0.5, '
    '"building_height_scale_m": 20.0, "uav_speed_mps": 10.0, "alpha_los": 2.1, "alpha_nlos": 4.0, "bs_power_w": '
    '40.0, "near_field_loss_db": -38.4, "bs_antenna_elements": 8, "noise_w": 8e-13, "handover_penalty": 0.5, '
    '"bs_height_m": 30.0, "bs_density_per_km2": 5.0, "uav_height_m": 100.0, "beamwidth_deg": 45.0, '
    '"episode_steps": 100, "step_s": 1.0, "n_candidates": 10, "n_interferers": 125, "turn_probability": 0.0, '
    '"fixed_heading": false, "initial_association": "random", "candidate_rule": "paper", "fading": "none", '
    '"nakagami_m_los": 10.0, "nakagami_m_nlos": 1.0, "ipnn_weights": null, "lookahead_steps": 0}'
)
#: (constructor arguments, the fields of the earlier JSON that differ from DEFAULT_JSON, as JSON).
CASES: tuple[tuple[dict[str, Any], str], ...] = (
    ({"candidate_rule": "predicted_sinr"}, '{"candidate_rule": "predicted_sinr"}'),
    ({"candidate_rule": "lookahead", "lookahead_steps": 8}, '{"candidate_rule": "lookahead", "lookahead_steps": 8}'),
    (
        {"candidate_rule": CandidateRule.LOOKAHEAD, "lookahead_steps": 8},
        '{"candidate_rule": "lookahead", "lookahead_steps": 8}',
    ),
    (
        {
            "fading": "nakagami",
            "initial_association": "closest",
            "fixed_heading": True,
            "ipnn_weights": "w.safetensors",
        },
        '{"fixed_heading": true, "initial_association": "closest", "fading": "nakagami", '
        '"ipnn_weights": "w.safetensors"}',
    ),
    (
        {"n_candidates": 12.0, "episode_steps": 99, "uav_height_m": 50, "turn_probability": 0.3},
        '{"uav_height_m": 50.0, "episode_steps": 99, "n_candidates": 12, "turn_probability": 0.3}',
    ),
)


def test_to_dict_gives_the_same_json_as_before() -> None:
    assert json.dumps(ReqibaConfig().to_dict()) == DEFAULT_JSON
    for given, changed in CASES:
        expected = {**json.loads(DEFAULT_JSON), **json.loads(changed)}  # keeps DEFAULT_JSON's key order
        got = ReqibaConfig(**given).to_dict()
        assert json.dumps(got) == json.dumps(expected), given
        assert type(got["candidate_rule"]) is str  # plain data: YAML writers and type checks see a str
        assert {k: type(v) for k, v in got.items()} == {k: type(v) for k, v in expected.items()}, given


def test_every_field_is_declared_once_with_its_rule() -> None:
    fields = dataclasses.fields(ReqibaConfig)
    assert all(RULE_KEY in f.metadata for f in fields)
    assert FIELD_CHOICES == {
        "initial_association": ("random", "closest", "strongest"),
        "candidate_rule": CANDIDATE_RULES,
        "fading": ("none", "nakagami"),
    }
    # each numeric rule refuses just past its ends and accepts its inclusive ends
    for f in fields:
        rule = rule_of(f)
        if not isinstance(rule, Number):
            continue
        for end, inclusive, step in ((rule.low, rule.low_inclusive, -1), (rule.high, rule.high_inclusive, 1)):
            if not math.isfinite(end):
                continue
            outside = end + step if rule.kind == "int" else end + step * 1e-9
            with pytest.raises(ValueError, match=rf"^{f.name}="):
                rule.check(f.name, outside)
            if inclusive:
                assert rule.check(f.name, end) == end
            else:
                with pytest.raises(ValueError, match=rf"^{f.name}=.* is out of range"):
                    rule.check(f.name, end)


def test_the_config_stores_the_candidate_rule_as_the_enum_and_reads_as_before() -> None:
    config = ReqibaConfig(candidate_rule="predicted_sinr")
    assert config.candidate_rule is CandidateRule.PREDICTED_SINR
    assert config == ReqibaConfig(candidate_rule=CandidateRule.PREDICTED_SINR)
    assert ReqibaConfig.from_dict(config.to_dict()) == config
    assert "candidate_rule='predicted_sinr'" in repr(config)
    assert field_defaults()["candidate_rule"] is CandidateRule.PAPER
    assert isinstance(rule_of(next(f for f in dataclasses.fields(ReqibaConfig) if f.name == "fading")), Choice)
    with pytest.raises(ValueError, match=r"^candidate_rule='best' is invalid: allowed values are \['paper', "):
        ReqibaConfig(candidate_rule="best")
    with pytest.raises(ValueError, match=r"^rule=3 is invalid: allowed values are \['paper', 'predicted_sinr'"):
        CandidateRule.parse(3, "rule")


def test_what_each_rule_implies() -> None:
    paper, predicted, lookahead = CandidateRule.PAPER, CandidateRule.PREDICTED_SINR, CandidateRule.LOOKAHEAD
    assert [r.predicts for r in CandidateRule] == [False, True, True]
    assert [r.distinct for r in CandidateRule] == [False, True, True]
    assert [r.plans_ahead for r in CandidateRule] == [False, False, True]
    assert [needed_base_stations(r, 10) for r in CandidateRule] == [5, 10, 10]
    assert [learned_scheme("raw", r) for r in CandidateRule] == [
        "ddqn_raw",
        "ddqn_raw_predicted_sinr",
        "ddqn_raw_lookahead",
    ]
    assert learned_label("ipnn", predicted) == "REQIBA (predicted-SINR candidates)"
    assert learned_label("none", "lookahead") == "DDQN (No Int., look-ahead)"
    assert learned_label("raw", paper) == "DDQN (With Int.)"
    assert parse_learned_scheme("ddqn_none_lookahead") == ("none", lookahead)
    assert parse_learned_scheme("ddqn_other") is None
    assert baseline_scheme("optimum_candidates", lookahead) == "optimum_candidates_lookahead"
    assert baseline_scheme("closest", lookahead) == "closest"
    assert scheme_label("genie_greedy_predicted_sinr") == "Genie greedy (predicted-SINR candidates)"
    with pytest.raises(ValueError, match=r"^candidate_rule='x' is invalid"):
        learned_scheme("ipnn", "x")
    with pytest.raises(ValueError, match=r"^candidate_rule='x' is invalid"):
        baseline_scheme("closest", "x")

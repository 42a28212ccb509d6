"""The presets: one frozen table, and the rl-zoo3 files that must hold the same values."""

from __future__ import annotations

import pytest
import yaml

from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.training.presets import PRESETS, get_preset, preset, preset_policy_kwargs, preset_scenario
from reqiba_sb3.zoo import CONFIG_DIR as ZOO_DIR

#: What a zoo file sets beyond the preset: how rl-zoo3 builds the policy and the metrics callback.
ZOO_ONLY = {"policy": "ReqibaPolicy", "callback": ["reqiba_sb3.callbacks.ReqibaMetricsCallback"]}


@pytest.mark.parametrize("name", [name for name, p in PRESETS.items() if p.zoo_file])
def test_each_zoo_file_holds_exactly_its_preset(name: str) -> None:
    found = get_preset(name)
    assert found.zoo_file is not None
    zoo = yaml.safe_load((ZOO_DIR / found.zoo_file).read_text())
    assert list(zoo) == ["Reqiba-v0"]
    entry = zoo["Reqiba-v0"]
    # the same keys both ways: a value added to, removed from or changed in either one fails here
    assert {k: v for k, v in entry.items() if k not in ZOO_ONLY} == found.zoo_entry(ReqibaConfig().episode_steps)
    assert {k: entry[k] for k in ZOO_ONLY} == ZOO_ONLY
    if found.scenario:
        ReqibaConfig(**entry["env_kwargs"])  # a valid scenario


def test_every_double_dqn_zoo_file_belongs_to_a_preset() -> None:
    files = {p.zoo_file for p in PRESETS.values()}
    assert {f.name for f in ZOO_DIR.glob("double_dqn*.yml")} == files - {None}


def test_the_table_cannot_be_changed_and_lookups_copy() -> None:
    with pytest.raises(TypeError):
        PRESETS["tiny"] = PRESETS["fast"]  # type: ignore[index]
    authors = PRESETS["authors"]
    with pytest.raises(TypeError):
        authors.hyperparams["gamma"] = 0.5  # type: ignore[index]
    with pytest.raises(TypeError):
        authors.policy_kwargs["features_extractor_kwargs"]["scaling"] = "ours"  # type: ignore[index]
    episodes, kwargs = preset("fast")
    kwargs["gamma"] = 0.5
    assert (episodes, preset("fast")[1]["gamma"]) == (500, 0.1)
    mixed = preset_policy_kwargs("authors", {"net_arch": [8]})
    mixed["features_extractor_kwargs"]["scaling"] = "ours"
    assert preset_policy_kwargs("authors") == {
        "architecture": "authors",
        "features_extractor_kwargs": {"scaling": "authors"},
    }
    scenario = preset_scenario("lookahead")
    scenario["lookahead_steps"] = 1
    assert preset_scenario("lookahead") == {"lookahead_steps": 8, "candidate_rule": "lookahead"}


def test_an_unknown_name_is_refused_naming_the_presets() -> None:
    for lookup in (get_preset, preset, preset_scenario, preset_policy_kwargs):
        with pytest.raises(
            ValueError, match=r"^preset='slow' is unknown: allowed \['authors', 'fast', 'lookahead', 'paper'\]$"
        ):
            lookup("slow")
    assert list(PRESETS) == ["paper", "fast", "lookahead", "authors"]  # the order the command line lists them

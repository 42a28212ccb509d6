"""``reqiba appendix``'s comparison of sweeps with and without fading (reqiba_sb3.experiments.appendix.text)."""

from __future__ import annotations

import csv

import pytest

from reqiba_sb3.cli.main import main
from reqiba_sb3.experiments.appendix.compute import read_sweep_rows
from reqiba_sb3.experiments.appendix.text import fading_section

COLUMNS = ("value", "protocol", "scheme", "label", "episodes", "normalised_throughput_ratio_of_means",
           "fraction_of_optimum_ratio_of_means", "handover_rate_per_min_mean")  # fmt: skip


def _rows(ratios: dict[str, float]) -> dict[tuple[str, str], dict[str, str]]:
    return {
        (protocol, scheme): {"label": scheme.upper(), "episodes": "7", "normalised_throughput_ratio_of_means": str(r),
                             "fraction_of_optimum_ratio_of_means": str(r / 3), "handover_rate_per_min_mean": "2.5"}
        for protocol in ("online", "heldout")
        for scheme, r in ratios.items()
    }  # fmt: skip


def test_the_answer_names_reqiba_against_closest_and_the_best_heuristic() -> None:
    heuristics = {"closest": 1.0, "omni_sinr": 0.6, "mean_distance": 1.25, "angle": 0.4}
    reference = _rows({**heuristics, "ddqn_ipnn": 1.75, "optimum": 3.0})
    fading = _rows({**heuristics, "omni_sinr": 1.1, "mean_distance": 0.5, "ddqn_ipnn": 1.65, "optimum": 3.0})
    text = fading_section(fading, reference, "Budget sentence.")
    assert text.startswith("Budget sentence.")
    # without fading the best heuristic is mean distance (1.25): 1.75 / 1.25 = 1.4; with fading omni SINR (1.1)
    assert "without fading, REQIBA = 1.750 x closest BS and 1.400 x the best heuristic (MEAN_DISTANCE)" in text
    assert "with fading, REQIBA = 1.650 x closest BS and 1.500 x the best heuristic (OMNI_SINR)" in text
    assert text.count("REQIBA's gain over the best heuristic changes by +7.1%.") == 2  # 1.5 / 1.4
    assert "Held-out: without fading" in text
    assert "| DDQN_IPNN | 0.583 | 0.550 | 2.50 | 2.50 | 1.750 | 1.650 |" in text
    assert text.count("episodes per cell ['7']") == 2
    assert "DDQN_NONE" not in text  # schemes missing from a sweep are left out


def test_read_sweep_rows(tmp_path) -> None:
    path = tmp_path / "height.csv"
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        w.writerow(["100.0", "online", "closest", "Closest BS", "3", "1.0", "0.4", "2.0"])
        w.writerow(["100.0", "heldout", "closest", "Closest BS", "3", "1.0", "0.6", "2.0"])
        w.writerow(["50.0", "online", "closest", "Closest BS", "3", "1.0", "0.5", "2.0"])
    rows = read_sweep_rows(path, 100)
    assert (
        set(rows) == {("online", "closest"), ("heldout", "closest")}
        and rows["online", "closest"]["fraction_of_optimum_ratio_of_means"] == 0.4
        and rows["online", "closest"]["episodes"] == 3
    )
    with pytest.raises(ValueError, match="no row at value 20"):
        read_sweep_rows(path, 20)


def test_cli_refuses_half_a_comparison(tmp_path, capsys) -> None:
    code = main(["appendix", "--out-dir", str(tmp_path), "--fading-sweep", str(tmp_path / "a.csv")])
    assert code == 2
    assert "--fading-sweep and --reference-sweep go together" in capsys.readouterr().err
    assert main(["appendix", "--out-dir", str(tmp_path), "--draws", "0"]) == 2
    assert "--draws=0 is invalid" in capsys.readouterr().err

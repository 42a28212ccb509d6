"""``python -m reqiba_sb3.cli.claim_metrics``: both normalised-throughput statistics of a claim
and the gain over the best of other schemes by each (hand-computed rows)."""

from __future__ import annotations

import pytest

from reqiba_sb3.cli.claim_metrics import main
from reqiba_sb3.experiments.sweep.claim_metrics import claim_rows


def row(scheme, rom, mor, value="100.0", protocol="online"):
    return {
        "protocol": protocol,
        "value": value,
        "scheme": scheme,
        "normalised_throughput_ratio_of_means": str(rom),
        "normalised_throughput_mean_of_ratios": str(mor),
    }


ROWS = [
    row("ddqn_ipnn", 1.74, 6.5),
    row("closest", 1.0, 1.0),
    row("omni_sinr", 0.7, 2.5),
    row("ddqn_ipnn", 1.2, 1.3, "20.0"),
    row("closest", 1.0, 1.0, "20.0"),
    row("omni_sinr", 1.1, 1.2, "20.0"),
]


def test_gain_over_the_best_by_each_statistic() -> None:
    (at20, at100) = claim_rows(ROWS, "ddqn_ipnn", ["closest", "omni_sinr"], ["online"])
    assert (at20["value"], at20["RoM"], at20["MoR"], at20["RoM best"]) == (20.0, 1.2, 1.3, "omni_sinr")
    assert (at100["RoM best"], at100["MoR best"]) == ("closest", "omni_sinr")  # each statistic picks its best
    assert at100["RoM gain"] == pytest.approx(0.74) and at100["MoR gain"] == pytest.approx(1.6)


def test_missing_rows_are_named(tmp_path, capsys) -> None:
    with pytest.raises(ValueError, match=r"schemes \['angle'\] have no online row at value 20"):
        claim_rows(ROWS, "ddqn_ipnn", ["angle"], ["online"])
    with pytest.raises(ValueError, match="has no row"):
        claim_rows(ROWS, "ddqn_raw")
    path = tmp_path / "s.csv"
    header = list(ROWS[0])
    path.write_text(",".join(header) + "\n" + "".join(",".join(r[h] for h in header) + "\n" for r in ROWS))
    assert main([str(path), "--scheme", "ddqn_ipnn", "--versus", "closest", "omni_sinr", "--protocol", "online"]) == 0
    out = capsys.readouterr().out
    assert "| online   | 100   | 1.740 | 6.500 |   closest |   +74.0% | omni_sinr |  +160.0% |" in out

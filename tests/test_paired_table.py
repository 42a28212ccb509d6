"""The paired comparison table over ``reqiba evaluate`` outputs, on hand-built episodes."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from reqiba_sb3.cli.paired_table import main
from reqiba_sb3.experiments.paired_table import paired_rows, read_episodes

COLUMNS = ("scheme", "seed", "throughput", "handover_rate_per_min", "optimum_throughput")


def write_episodes(path: Path, rows: list[tuple[str, int, float, float, float]]) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    with open(path / "episodes.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(COLUMNS)
        writer.writerows(rows)
    return path


@pytest.fixture
def three_episodes(tmp_path: Path) -> Path:
    # optimum 100, 200, 300 on seeds 7, 8, 9; "a" beats "ref" by 10, 20, 30 (seed 9 of "b" is missing)
    return write_episodes(
        tmp_path / "h150",
        [
            ("ref", 7, 80.0, 6.0, 100.0),
            ("ref", 8, 160.0, 12.0, 200.0),
            ("ref", 9, 240.0, 9.0, 300.0),
            ("a", 7, 90.0, 3.0, 100.0),
            ("a", 8, 180.0, 6.0, 200.0),
            ("a", 9, 270.0, 3.0, 300.0),
            ("b", 7, 60.0, 0.0, 100.0),
            ("b", 8, 200.0, 6.0, 200.0),
        ],
    )


def test_fractions_ratios_and_paired_ci_match_hand_computed_values(three_episodes: Path) -> None:
    rows = {r.scheme: r for r in paired_rows(read_episodes(str(three_episodes / "episodes.csv")), "ref")}
    a = rows["a"]
    assert a.episodes == 3
    assert a.fraction_of_optimum == pytest.approx(540 / 600)
    assert a.ratio_to_reference == pytest.approx(540 / 480)
    # "a" is 9/8 of "ref" on every episode: any paired draw of episodes gives 9/8, an interval of no width
    assert a.ratio_ci == pytest.approx((9 / 8, 9 / 8))
    assert a.handovers_per_min == pytest.approx(4.0)
    # "b" is paired on the two seeds both played: 260 vs the ref's 240 there; its draws: 60/80, 200/160, 260/240
    b = rows["b"]
    assert b.episodes == 2
    assert b.ratio_to_reference == pytest.approx(260 / 240)
    assert b.fraction_of_optimum == pytest.approx(260 / 300)
    assert b.ratio_ci == pytest.approx((60 / 80, 200 / 160))
    # the reference against itself: ratio 1, an empty interval at 1
    assert rows["ref"].ratio_to_reference == pytest.approx(1.0)
    assert rows["ref"].ratio_ci == (1.0, 1.0)


def test_cli_prints_a_line_per_scenario_and_scheme(three_episodes: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(three_episodes), "--reference", "ref", "--labels", "150 m"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 2 + 3 + 2
    assert out[0].startswith(
        "| scenario | scheme | episodes | throughput (bit/s/Hz) | throughput / optimum (ratio of means)"
    )
    assert "| 150 m | a | 3 | 180.0 [" in out[3] and "| 0.900 [" in out[3] and "| 1.1250 |" in out[3]
    assert out[-1].startswith("[low, high] = 95% percentile-bootstrap interval")


def test_unknown_reference_and_bad_file_are_one_clear_error(
    three_episodes: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit):
        main([str(three_episodes), "--reference", "nope"])
    assert "reference='nope' is not in the episodes: allowed ['a', 'b', 'ref']" in capsys.readouterr().err
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "episodes.csv").write_text("x,y\n1,2\n")
    with pytest.raises(SystemExit):
        main([str(tmp_path / "bad"), "--reference", "ref"])
    assert "is not an episodes.csv of reqiba evaluate" in capsys.readouterr().err

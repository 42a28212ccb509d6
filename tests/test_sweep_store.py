"""The sweep store survives damage: a truncated, empty, ``null``, garbled or edited point file, records
that are missing or malformed, and a deleted model of a finished point are each named in one warning
line, shown as to-do by ``--plan``, and recomputed (to the same numbers) by the next run."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.cli.main import main
from reqiba_sb3.experiments import DamagedPointError, PointSpec, PointStore, SweepSettings, plan_points, run_sweeps

ARGS = [
    "sweep",
    "height",
    "--values",
    "50",
    "--preset",
    "fast",
    "--episodes",
    "4",
    "--last-k",
    "2",
    "--eval-episodes",
    "2",
    "--interference",
    "none",
    "--schemes",
    "closest",
    "optimum",
    "--hyperparams",
    "batch_size=8",
    "learning_starts=10",
    "buffer_size=100",
    "--env",
    "episode_steps=6",
    "n_interferers=10",
    "--workers",
    "1",
    "--no-tensorboard",
    "--no-plots",
]


BASE = ReqibaConfig(episode_steps=6, n_interferers=10)  # the --env of ARGS


def settings() -> SweepSettings:
    return SweepSettings(
        base=BASE,
        preset="fast",
        episodes=4,
        last_k=2,
        eval_episodes=2,
        interference=("none",),
        schemes=("closest", "optimum"),
        overrides={"batch_size": 8, "learning_starts": 10, "buffer_size": 100},
        tensorboard=False,
    )


def specs() -> dict[str, PointSpec]:
    """The three points of ARGS, by kind."""
    return {s.kind: s for s in plan_points(BASE.replace(uav_height_m=50.0), settings())}


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("store") / "sweep"
    assert main([*ARGS, "--out-dir", str(out)]) == 0
    return out


def edit_json(change: Callable[[dict], None]) -> Callable[[Path], None]:
    def damage(path: Path) -> None:
        data = json.loads(path.read_text())
        change(data)
        path.write_text(json.dumps(data))

    return damage


DAMAGE: dict[str, tuple[str, Callable[[Path], None], str]] = {
    # name: (kind of point damaged, damage, words of the warning)
    "truncated": ("baselines_heldout", lambda p: p.write_text(p.read_text()[: p.stat().st_size // 2]), "unreadable"),
    "empty": ("baselines_online", lambda p: p.write_text(""), "unreadable"),
    "null": ("train", lambda p: p.write_text("null"), "expected a JSON object, got NoneType"),
    "not utf-8": ("train", lambda p: p.write_bytes(b"\xff\xfe\x00garbage"), "unreadable"),
    "records empty": ("baselines_heldout", edit_json(lambda d: d.update(records=[])), "expected {'online': 0, "),
    "a record missing": ("train", edit_json(lambda d: d["records"].pop()), "records per protocol"),
    "a record garbled": (
        "baselines_online",
        edit_json(lambda d: d["records"][0].update(throughput="12.5")),
        "record 0: throughput=",
    ),
    "a field missing": ("train", edit_json(lambda d: d["records"][3].pop("episode")), "record 3: fields"),
    "spec edited": (
        "baselines_online",
        edit_json(lambda d: d["spec"]["params"].update(seed=9)),
        "does not hold the point",
    ),
}


@pytest.mark.parametrize("case", [*DAMAGE, "model deleted"])
def test_damaged_point_is_named_planned_and_recomputed(finished, tmp_path, capsys, case) -> None:
    out = tmp_path / "sweep"
    shutil.copytree(finished, out)
    spec = specs()["train" if case == "model deleted" else DAMAGE[case][0]]
    path = PointStore(out).path(spec)
    model = out / "models" / spec.group / f"{spec.stem}.zip"
    if case == "model deleted":
        model.unlink()
        words = "1 file(s) it produced are missing, e.g. models/"
    else:
        DAMAGE[case][1](path)
        words = DAMAGE[case][2]
    with pytest.raises(DamagedPointError, match=f"point file {path}"):
        PointStore(out).load(spec)

    assert main([*ARGS, "--out-dir", str(out), "--plan"]) == 0
    plan = capsys.readouterr().out.splitlines()
    assert len(plan) == 3
    mine = [line for line in plan if spec.name in line]
    assert len(mine) == 1 and mine[0].startswith("to run") and str(path) in mine[0] and words in mine[0]
    assert all(line.startswith("finished") for line in plan if line not in mine)

    assert main([*ARGS, "--out-dir", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    warnings = [line for line in lines if line.startswith("warning:")]
    assert warnings == [line for line in lines if str(path) in line]  # one line, naming the file
    assert len(warnings) == 1 and words in warnings[0] and warnings[0].endswith("recomputing it")
    assert any(line.startswith("[1/1] finished " + spec.name) for line in lines)
    assert "1 point(s) computed, 2 reused" in lines[-1]
    assert PointStore(out).load(spec) is not None  # sound again
    assert (out / "height.csv").read_text() == (finished / "height.csv").read_text()  # the same numbers
    if spec.kind == "train":
        assert model.read_bytes()[:2] == b"PK"  # the model was written again


def test_records_must_be_complete_for_the_point() -> None:
    """Record counts follow from the spec alone (what makes an empty or short point detectable)."""
    s = specs()
    assert s["train"].expected_records() == {"online": 4, "heldout": 2}
    assert s["baselines_online"].expected_records() == {"online": 2 * 2, "heldout": 0}
    assert s["baselines_heldout"].expected_records() == {"online": 0, "heldout": 2 * 2}


def test_run_sweeps_logs_one_warning_per_damaged_point(finished, tmp_path) -> None:
    out = tmp_path / "sweep"
    shutil.copytree(finished, out)
    for kind in ("train", "baselines_online"):
        PointStore(out).path(specs()[kind]).write_text("{")
    logs: list[str] = []
    report = run_sweeps(
        ["height"], values={"height": [50]}, settings=settings(), out_dir=out, workers=1, plot=False, log=logs.append
    )
    warned = [line for line in logs if line.startswith("warning:")]
    assert len(warned) == 2 and len(report.ran) == 2 and len(report.skipped) == 1
    assert (out / "height.csv").read_text() == (finished / "height.csv").read_text()

"""Backends: the local process pool and a local Ray instance give the same results as a serial run."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.experiments import SweepSettings, run_sweeps
from reqiba_sb3.experiments.sweep.backends import ProcessPoolBackend, RayBackend, SerialBackend, make_backend

SETTINGS = SweepSettings(
    base=ReqibaConfig(episode_steps=10, n_interferers=20),
    preset="fast",
    episodes=8,
    last_k=4,
    eval_episodes=2,
    seeds=(0, 3),
    interference=("ipnn", "raw"),
    schemes=("closest", "random", "prior_supervised", "optimum"),
    overrides={"batch_size": 16, "learning_starts": 20, "buffer_size": 500},
    save_models=False,
    tensorboard=False,
)
VALUES = {"height": [40.0, 120.0]}


def sweep(out: Path, **kwargs):
    return run_sweeps(
        ["height"], values=VALUES, settings=SETTINGS, out_dir=out, plot=False, log=lambda _: None, **kwargs
    )


def point_records(out: Path) -> dict[str, list]:
    files = sorted((out / "points").rglob("*.json"))
    return {str(p.relative_to(out)): json.loads(p.read_text())["records"] for p in files}


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    report = sweep(out, workers=1)
    return out, report


def _same_as_serial(serial, out: Path, report) -> None:
    ref_out, ref = serial
    # 2 values x (2 variants x 2 seeds + 2 online-baseline points + 1 held-out point)
    assert len(report.ran) == len(ref.ran) == 2 * (4 + 2 + 1)
    assert point_records(out) == point_records(ref_out)  # bit-identical per-episode records
    assert (out / "height.csv").read_text() == (ref_out / "height.csv").read_text()


@pytest.mark.integration
def test_process_pool_matches_serial(serial, tmp_path) -> None:
    out = tmp_path / "pool"
    _same_as_serial(serial, out, sweep(out, workers=2))


@pytest.mark.integration
def test_ray_matches_serial(serial, tmp_path) -> None:
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, logging_level="error")
    try:
        backend = make_backend("ray")
        assert isinstance(backend, RayBackend) and "2 CPUs" in backend.describe()
        out = tmp_path / "ray"
        _same_as_serial(serial, out, sweep(out, backend=backend))
        backend.close()
        assert ray.is_initialized()  # the backend leaves an instance it did not start running
    finally:
        ray.shutdown()


def _fail_on_two(x: int) -> int:
    if x == 2:
        raise ArithmeticError("two")
    return 10 * x


@pytest.mark.parametrize("backend", [SerialBackend(), ProcessPoolBackend(2)], ids=["serial", "pool"])
def test_backends_report_failures_per_item(backend) -> None:
    results = dict(backend.run(_fail_on_two, [0, 1, 2, 3]))
    assert [results[i] for i in (0, 1, 3)] == [0, 10, 30]
    assert isinstance(results[2], ArithmeticError) and str(results[2]) == "two"


def test_make_backend_choices() -> None:
    assert isinstance(make_backend("local", workers=1), SerialBackend)
    assert isinstance(make_backend("local", workers=3), ProcessPoolBackend)
    with pytest.raises(ValueError, match=r"address='auto' is only used by backend='ray'"):
        make_backend("local", address="auto")

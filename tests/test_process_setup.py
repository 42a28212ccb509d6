"""What every reqiba command sets up for its process: glibc's allocator (tune_allocator, a refusal without side
effects where there is no mallopt) and one BLAS thread (limit_blas_threads)."""

from __future__ import annotations

import ctypes
import sys

import pytest

from reqiba_sb3.cli import main as cli
from reqiba_sb3.common import process
from reqiba_sb3.common.process import limit_blas_threads, tune_allocator


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt is Linux's")
def test_glibc_takes_the_thresholds() -> None:
    assert tune_allocator() is True


def test_nothing_is_done_without_a_c_library_that_has_mallopt(monkeypatch: pytest.MonkeyPatch) -> None:
    def missing(name: str) -> ctypes.CDLL:
        raise OSError(f"{name}: cannot open shared object file")

    monkeypatch.setattr(process.ctypes, "CDLL", missing)
    assert tune_allocator() is False
    monkeypatch.setattr(process.sys, "platform", "darwin")
    assert tune_allocator() is False


def test_blas_runs_on_the_threads_it_is_given() -> None:
    from threadpoolctl import threadpool_info, threadpool_limits

    with threadpool_limits(limits=2, user_api="blas"):  # restored after the test
        assert limit_blas_threads(1) is True
        assert {info["num_threads"] for info in threadpool_info() if info["user_api"] == "blas"} == {1}
    with pytest.raises(ValueError, match="blas_threads"):
        limit_blas_threads(0)


def test_every_reqiba_command_sets_up_its_process_first(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[str] = []
    monkeypatch.setattr(process, "tune_allocator", lambda: calls.append("allocator") or True)
    monkeypatch.setattr(process, "limit_blas_threads", lambda n: calls.append(f"blas={n}") or True)
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    assert calls == ["allocator", "blas=1"]

"""tune_allocator: glibc's mallopt where there is one, a refusal without side effects elsewhere."""

from __future__ import annotations

import ctypes
import sys

import pytest

from reqiba_sb3 import allocator, cli
from reqiba_sb3.allocator import tune_allocator


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt is Linux's")
def test_glibc_takes_the_thresholds() -> None:
    assert tune_allocator() is True


def test_nothing_is_done_without_a_c_library_that_has_mallopt(monkeypatch: pytest.MonkeyPatch) -> None:
    def missing(name: str) -> ctypes.CDLL:
        raise OSError(f"{name}: cannot open shared object file")

    monkeypatch.setattr(allocator.ctypes, "CDLL", missing)
    assert tune_allocator() is False
    monkeypatch.setattr(allocator.sys, "platform", "darwin")
    assert tune_allocator() is False


def test_every_reqiba_command_tunes_the_allocator_first(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[str] = []
    monkeypatch.setattr(cli, "tune_allocator", lambda: calls.append("tuned") or True)
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    assert calls == ["tuned"]

"""Progress bars: a line every 10 % where there is no terminal, a live bar where there is one."""

from __future__ import annotations

import io
import re

import pytest

from reqiba_sb3.common.progress import LogProgress, is_interactive, progress_bar


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def _percentages(text: str) -> list[int]:
    return [int(m) for m in re.findall(r"(\d+)% \(", text)]


def test_hundred_updates_write_ten_lines_at_each_tenth() -> None:
    out = io.StringIO()
    bar = progress_bar(total=100, desc="evaluate", unit="episode", file=out)
    assert isinstance(bar, LogProgress)
    for _ in range(100):
        bar.update(1)
    bar.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 10
    assert _percentages(out.getvalue()) == [10, 20, 30, 40, 50, 60, 70, 80, 90, 100]
    assert lines[0].startswith("evaluate: 10% (10/100 episodes), ")
    assert "left" in lines[0] and "left" not in lines[-1]  # an estimate until the end
    assert "\r" not in out.getvalue()


def test_iterating_yields_every_item_and_reports_tenths() -> None:
    out = io.StringIO()
    seen = list(progress_bar(range(50), desc="seeds", file=out))
    assert seen == list(range(50))
    assert _percentages(out.getvalue()) == [10, 20, 30, 40, 50, 60, 70, 80, 90, 100]


def test_large_updates_write_one_line_per_update_that_crosses_a_tenth() -> None:
    out = io.StringIO()
    bar = LogProgress(total=100, file=out)
    for n in (35, 3, 35, 30):  # 35, 38 (no new tenth), 73, 103
        bar.update(n)
    bar.close()
    assert _percentages(out.getvalue()) == [35, 73, 103]


def test_a_run_stopped_early_ends_with_where_it_stopped() -> None:
    out = io.StringIO()
    with LogProgress(total=200, unit="step", file=out) as bar:
        bar.update(110)
        bar.set_postfix(val_rmse_db="0.213")
    lines = out.getvalue().splitlines()
    assert _percentages(out.getvalue()) == [55, 55]
    assert lines[-1].endswith(", val_rmse_db=0.213")


def test_without_a_total_one_line_when_closed() -> None:
    out = io.StringIO()
    items = list(LogProgress(iter("abcdefg"), unit="trial", desc="trials", file=out))
    assert items == list("abcdefg")
    assert re.fullmatch(r"trials: 7 trials in \d+\.\d s\n", out.getvalue())


def test_disabled_writes_nothing() -> None:
    out = io.StringIO()
    bar = LogProgress(total=10, file=out, disable=True)
    bar.update(10)
    bar.close()
    assert out.getvalue() == ""


def test_a_terminal_gets_a_live_tqdm_bar() -> None:
    from tqdm.auto import tqdm

    term = FakeTerminal()
    assert is_interactive(term) and not is_interactive(io.StringIO())
    bar = progress_bar(total=5, file=term)
    assert isinstance(bar, tqdm)
    bar.update(5)
    bar.close()
    assert "\r" in term.getvalue()  # redrawn in place


def test_every_outside_zero_one_is_refused() -> None:
    with pytest.raises(ValueError, match=r"every=0 is invalid"):
        LogProgress(total=10, every=0)


def test_time_left_is_the_rate_since_the_restart(monkeypatch: pytest.MonkeyPatch) -> None:
    """A warm-up of 100 units in 1 s, then 100 units in 10 s: the estimate is 800 units at 0.1 s each."""
    clock = [0.0]
    monkeypatch.setattr("reqiba_sb3.common.progress.time.monotonic", lambda: clock[0])
    bar = LogProgress(total=1000, file=io.StringIO())
    clock[0], bar.n = 1.0, 100
    assert bar.seconds_left() == pytest.approx(9.0)  # 900 units at the warm-up's 0.01 s: far too short
    bar.restart_rate()
    clock[0], bar.n = 11.0, 200
    assert bar.seconds_left() == pytest.approx(80.0)
    bar.update(0)
    clock[0] = 12.0
    bar.n = 1000
    assert bar.seconds_left() is None  # done


def test_learn_reports_every_tenth_of_the_steps_on_stderr(
    make_small_env, tiny_dqn, capsys: pytest.CaptureFixture[str]
) -> None:
    from reqiba_sb3.callbacks.progress import LearnProgressCallback, learn_progress_callback

    callback = learn_progress_callback()
    assert isinstance(callback, LearnProgressCallback)
    model = tiny_dqn(make_small_env())
    model.learn(total_timesteps=200, callback=callback, progress_bar=False)
    out, err = capsys.readouterr()
    assert out == ""
    lines = err.splitlines()
    assert _percentages(err) == [10, 20, 30, 40, 50, 60, 70, 80, 90, 100]
    assert lines[0].startswith("training: 10% (20/200 steps), ")


def test_learn_restarts_the_estimate_when_the_warm_up_ends(make_small_env, tiny_dqn) -> None:
    from reqiba_sb3.callbacks.progress import LearnProgressCallback

    model = tiny_dqn(make_small_env())
    model.learning_starts = 50
    callback = LearnProgressCallback(file=io.StringIO())
    model.learn(total_timesteps=200, callback=callback, progress_bar=False)
    assert callback.bar._rate_n == 50  # the rate of the estimate counts from the first gradient step on


def test_a_terminal_gets_the_same_live_bar_for_training(make_small_env, tiny_dqn) -> None:
    from tqdm.auto import tqdm

    from reqiba_sb3.callbacks.progress import LearnProgressCallback

    term = FakeTerminal()
    callback = LearnProgressCallback(file=term)
    tiny_dqn(make_small_env()).learn(total_timesteps=50, callback=callback, progress_bar=False)
    assert isinstance(callback.bar, tqdm) and "training" in term.getvalue() and "\r" in term.getvalue()

"""Every error a user can cause in ``reqiba <command>`` is one line naming the file or field, status 2."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from reqiba_sb3.cli.main import USAGE_ERROR, main

ROOT = Path(__file__).resolve().parents[1]


def one_error_line(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    """Run ``reqiba argv``: status 2 and exactly one stderr line ``reqiba <command>: error: ...``."""
    code = main(argv)
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == USAGE_ERROR, (code, err)
    assert len(lines) == 1, err
    assert lines[0].startswith(f"reqiba {argv[0]}: error: "), lines[0]
    assert "Traceback" not in err
    return lines[0]


def test_missing_model_file_names_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nope.zip"
    line = one_error_line(capsys, ["evaluate", "--schemes", "none", "--model", str(missing), "--no-progress"])
    assert str(missing) in line and "not found" in line


@pytest.mark.parametrize("command", ["train", "evaluate"])
def test_corrupt_yaml_file_names_the_file_and_line(
    command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "settings.yml"
    bad.write_text("env:\n  uav_height_m: 50\n  noise_w: [8e-13\nepisodes: 3\n")
    extra = ["--schemes", "closest", "--episodes", "1", "--no-progress", "--out-dir", str(tmp_path)]
    line = one_error_line(capsys, [command, "--config", str(bad), *(extra if command == "evaluate" else [])])
    assert str(bad) in line and "not valid YAML" in line and "line 4" in line


def test_missing_and_non_mapping_settings_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "train.yml"
    assert str(missing) in one_error_line(capsys, ["train", "--config", str(missing)])
    listed = tmp_path / "list.yml"
    listed.write_text("- 1\n- 2\n")
    line = one_error_line(capsys, ["train", "--config", str(listed)])
    assert str(listed) in line and "must hold a mapping" in line
    typed = tmp_path / "typed.yml"
    typed.write_text("hyperparams: [batch_size, 3]\n")
    line = one_error_line(capsys, ["train", "--config", str(typed)])
    assert str(typed) in line and "'hyperparams' must be a mapping" in line
    old = tmp_path / "old.yml"
    old.write_text("variant: none\n")
    line = one_error_line(capsys, ["train", "--config", str(old)])
    assert "['variant'] renamed: use ['interference']" in line


@pytest.mark.parametrize(
    ("hyperparams", "fragments"),
    [
        (["no_such_param=3"], ["unknown DoubleDQN hyperparameter(s) ['no_such_param']", "'batch_size'", "'gamma'"]),
        (["batch_size=0"], ["hyperparameter batch_size=0 is invalid", "an integer in [1, 65536]"]),
        (["batch_size=abc"], ["hyperparameter batch_size='abc' is invalid", "an integer in [1, 65536]"]),
        (["gamma=5"], ["hyperparameter gamma=5 is invalid", "a number in [0, 1]"]),
        (["buffer_size=10**10"], ["hyperparameter buffer_size='10**10' is invalid", "an integer"]),
        (["buffer_size=10000000000"], ["buffer_size=10000000000 is too large", "GiB budget", "allowed buffer_size <="]),
        (["train_freq=0"], ["hyperparameter train_freq=0 is invalid"]),
        (["seed=3"], ["hyperparameter 'seed' cannot be overridden: use --seed"]),
        (["exploration_final_eps=0.5", "exploration_initial_eps=0.2"], ["exploration_final_eps <= exploration_"]),
    ],
)
def test_bad_hyperparameters_are_refused_before_training(
    hyperparams: list[str], fragments: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    line = one_error_line(capsys, ["train", "--hyperparams", *hyperparams, "--output", str(tmp_path / "m.zip")])
    for fragment in fragments:
        assert fragment in line, line
    assert not (tmp_path / "m.zip").exists()


@pytest.mark.parametrize(
    ("argv", "fragments"),
    [
        (["--n-envs", "0"], ["n_envs=0 is invalid: allowed an integer in 1..256"]),
        (["--episodes", "0"], ["episodes=0 is invalid: allowed an integer >= 1"]),
        (["--seed", "-1"], ["seed=-1 is invalid: allowed an integer in 0..4294967295"]),
        (["--eval-freq", "-5"], ["eval_freq=-5 is invalid"]),
        (["--env", "handover_penalty=3"], ["handover_penalty=3 is out of range: allowed [0, 1]"]),
        (["--env", "uav_hieght_m=3"], ["unknown ReqibaConfig field(s) ['uav_hieght_m']"]),
        (["--hyperparams", "batch_size"], ["--hyperparams entry 'batch_size' is invalid: expected KEY=VALUE"]),
        (["--n-interferers", "1000000000"], ["n_interferers=1000000000 is too large", "allowed n_interferers <="]),
        (["--env", "bs_power_w=1e308", "bs_antenna_elements=100"], ["bs_power_w=1e+308 is out of range"]),
    ],
)
def test_bad_train_values_name_the_field(
    argv: list[str], fragments: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    line = one_error_line(capsys, ["train", *argv, "--output", str(tmp_path / "m.zip")])
    for fragment in fragments:
        assert fragment in line, line


def test_ipnn_trained_for_another_channel_is_refused_before_training(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "m.zip"
    argv = ["train", "--env", "alpha_los=3", "--preset", "fast", "--episodes", "11", "--output", str(out)]
    line = one_error_line(capsys, argv)
    assert "IPNN weights file" in line and "alpha_los" in line
    assert not out.exists()


def test_output_that_cannot_be_written_is_refused_before_training(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    line = one_error_line(capsys, ["train", "--episodes", "1", "--output", str(tmp_path)])
    assert f"--output {tmp_path} is a directory" in line
    blocker = tmp_path / "file"
    blocker.write_text("")
    line = one_error_line(capsys, ["train", "--episodes", "1", "--output", str(blocker / "m.zip")])
    assert f"its directory {blocker} is a file" in line


def test_evaluate_and_demo_refuse_an_unwritable_out_dir_before_running(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    for command in (["evaluate", "--schemes", "closest", "--episodes", "1"], ["demo", "--episodes", "1"]):
        line = one_error_line(capsys, [*command, "--out-dir", str(blocker)])
        assert f"--out-dir {blocker} is a file: allowed a directory" in line
    assert "[1/4]" not in capsys.readouterr().out  # nothing ran
    line = one_error_line(capsys, ["demo", "--episodes", "0"])
    assert "--episodes=0 is invalid" in line


def test_pickled_dataset_files_are_refused_without_a_hint_to_unpickle(tmp_path: Path) -> None:
    import numpy as np

    from reqiba_sb3.baselines.prior.dataset import PriorDataset
    from reqiba_sb3.training.ipnn_dataset import load_dataset

    bad = tmp_path / "pickled.npz"
    np.savez(bad, metadata=np.array([{"format": "x"}], dtype=object), features=np.array([object()]))
    with pytest.raises(ValueError, match=r"not a file of plain arrays \(pickled data is never loaded\)") as ipnn_err:
        load_dataset(bad)
    with pytest.raises(ValueError, match=r"not a file of plain arrays \(pickled data is never loaded\)") as prior_err:
        PriorDataset.load(bad)
    assert "allow_pickle" not in str(ipnn_err.value) + str(prior_err.value)


def test_too_short_a_run_warns_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "m.zip"
    argv = ["train", "--episodes", "3", "--env", "episode_steps=20", "--output", str(out), "--no-progress-bar"]
    assert main([*argv, "--tensorboard-log", str(tmp_path / "tb")]) == 0  # fast preset: learning_starts=1000
    err = capsys.readouterr().err
    warnings = [line for line in err.splitlines() if "warning" in line]
    assert warnings == [
        "reqiba train: warning: no gradient step will happen (60 env steps (3 episodes x 20 steps) do not pass "
        "learning_starts=1000; train for at least 51 episodes or lower learning_starts): the saved model is untrained"
    ], err
    assert out.is_file()


def test_argparse_errors_keep_their_format(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["train", "--preset", "slow"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: reqiba train") and "reqiba train: error: argument --preset: invalid choice" in err
    with pytest.raises(SystemExit):
        main(["train", "--interference", "variant"])
    assert "(choose from 'ipnn', 'none', 'raw')" in capsys.readouterr().err  # INTERFERENCE_MODES


@pytest.mark.parametrize("bug", [ValueError("a bug"), KeyError("a bug")])
def test_an_internal_bug_keeps_its_traceback(
    bug: Exception, monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Only the project's user errors (and OSError, MemoryError) become one line: a plain ValueError
    or KeyError raised inside the code is a bug, and propagates with its traceback."""
    from reqiba_sb3.cli import evaluate

    def broken(*args: object, **kwargs: object) -> None:
        raise bug

    monkeypatch.setattr(evaluate, "evaluate_schemes", broken)
    argv = ["evaluate", "--schemes", "closest", "--episodes", "1", "--no-progress", "--out-dir", str(tmp_path)]
    with pytest.raises(type(bug), match="a bug"):
        main(argv)
    assert "error:" not in capsys.readouterr().err


def test_debug_shows_the_traceback(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(ValueError, match="handover_penalty=3 is out of range"):
        main(["--debug", "train", "--env", "handover_penalty=3"])


def test_the_console_script_prints_one_line_and_exits_2(tmp_path: Path) -> None:
    script = Path(sys.executable).parent / "reqiba"
    command = [str(script)] if script.is_file() else [sys.executable, "-m", "reqiba_sb3.cli.main"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    bad = tmp_path / "scenario.yml"
    bad.write_text("uav_height_m: [1\n")
    out = subprocess.run(
        [*command, "evaluate", "--config", str(bad), "--schemes", "closest", "--out-dir", str(tmp_path)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        check=False,
    )
    assert out.returncode == 2, out.stderr
    assert out.stderr.count("\n") == 1 and out.stderr.startswith("reqiba evaluate: error: config file "), out.stderr
    assert str(bad) in out.stderr


def test_non_utf8_and_invalid_json_files_name_the_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    binary = tmp_path / "settings.yml"
    binary.write_bytes(b"env:\n  uav_height_m: \xff\xfe\n")
    line = one_error_line(capsys, ["train", "--config", str(binary)])
    assert f"settings file {binary} is not UTF-8 text" in line
    broken = tmp_path / "settings.json"
    broken.write_text('{"env": {"uav_height_m": 50,}}')
    line = one_error_line(capsys, ["train", "--config", str(broken)])
    assert f"settings file {broken} is not valid JSON" in line and "line 1" in line


def test_ctrl_c_is_one_line(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    from reqiba_sb3.cli import train as training_cli

    def interrupted(args: object) -> int:
        raise KeyboardInterrupt

    monkeypatch.setattr(training_cli, "run", interrupted)
    assert main(["train"]) == 130
    assert capsys.readouterr().err == "reqiba train: interrupted\n"

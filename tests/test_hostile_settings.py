"""Hostile settings: torch options torch refuses, unhashable values, huge echoed values, settings that
allocate gigabytes, configured files read without a limit, sparse buildings, seeds past 2**32, and a
model that could not be saved after training. Each is one line naming the field or file, before any
training starts (each test is one failure class of an independent attack on the readers)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.cli.main import USAGE_ERROR, main
from reqiba_sb3.common.errors import MAX_WORD_CHARS, ReqibaError, ReqibaFileError, ReqibaValueError
from reqiba_sb3.model_files import INFO_ENTRY, load_model
from reqiba_sb3.training import make_model, train
from tests.model_file_crafting import info_of, rewrite

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "reqiba_sb3" / "data" / "demo_reqiba.zip"
TINY_ENV = ReqibaConfig(episode_steps=20, n_interferers=20)


def user_chars(text: str) -> int:
    """Characters of an error line besides the paths in it (the user's own, e.g. a long temporary directory)
    and the list of allowed names some errors end with."""
    return len(re.sub(r"allowed[^[]{0,20}\[[^]]*\]$", "allowed L", re.sub(r"/[^\s:']+", "P", text)))


def one_line(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    """Run ``reqiba argv``: status 2, one stderr line under 300 characters besides paths, no word over
    MAX_WORD_CHARS (a value echoed whole), no traceback."""
    code = main(argv)
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == USAGE_ERROR and len(lines) == 1 and "Traceback" not in err, err[:2000]
    assert user_chars(lines[0]) < 300 and max(map(len, lines[0].split())) <= MAX_WORD_CHARS, lines[0]
    return lines[0]


def crafted(tmp_path: Path, edit) -> Path:
    info = info_of(DEMO)
    edit(info)
    return rewrite(DEMO, tmp_path / "crafted.zip", entries={INFO_ENTRY: json.dumps(info).encode()})


def refused_file(path: Path, pattern: str) -> str:
    with pytest.raises(ReqibaFileError, match=pattern) as err:
        load_model(path)
    text = str(err.value)
    assert "\n" not in text and user_chars(text) < 300, text
    return text


# ------------------------------------------------------------------- F6: torch option combinations
@pytest.mark.parametrize(
    "options",
    [{"fused": True, "foreach": True}, {"fused": True, "differentiable": True}, {"no_such_option": 1}, {"lr": -1}],
)
def test_optimizer_options_torch_refuses_are_one_line_before_training(
    tmp_path: Path, options: dict, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(ReqibaValueError, match=r"policy_kwargs: optimizer Adam refuses optimizer_kwargs"):
        make_model(TINY_ENV, preset_name="fast", policy_kwargs={"optimizer_kwargs": options})
    settings = tmp_path / "s.yml"
    settings.write_text(json.dumps({"policy_kwargs": {"optimizer_kwargs": options}}))
    line = one_line(capsys, ["train", "--config", str(settings), "--output", str(tmp_path / "m.zip")])
    assert "optimizer Adam refuses optimizer_kwargs" in line
    assert not (tmp_path / "m.zip").exists()
    path = crafted(tmp_path, lambda i: i["policy"]["kwargs"].update(optimizer_kwargs=options))
    refused_file(path, r"optimizer Adam refuses optimizer_kwargs")


@pytest.mark.parametrize("device", ["meta", "mps", "xla", "cuda:x", 3])
def test_devices_that_cannot_train_here_are_refused(device: object) -> None:
    pattern = r"hyperparameter device=.* is invalid: allowed \"auto\", \"cpu\" or \"cuda\[:N\]\""
    if device == "mps":
        import torch

        if getattr(torch.backends, "mps", None) is not None and torch.backends.mps.is_available():
            pytest.skip("this machine has an MPS backend")
    with pytest.raises(ReqibaValueError, match=pattern):
        train(TINY_ENV, preset_name="fast", episodes=1, overrides={"device": device})


# ------------------------------------------------------------------- F7: unhashable values
@pytest.mark.parametrize("value", [["ipnn"], {"a": 1}])
def test_unhashable_interference_is_one_line(tmp_path: Path, value: object, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(ReqibaValueError, match=r"interference=.* (is invalid|conflicts)"):
        make_model(TINY_ENV, preset_name="fast", policy_kwargs={"features_extractor_kwargs": {"interference": value}})
    settings = tmp_path / "s.yml"
    settings.write_text(json.dumps({"interference": value}))
    assert "interference=" in one_line(capsys, ["train", "--config", str(settings)])
    path = crafted(tmp_path, lambda i: i["policy"]["kwargs"]["features_extractor_kwargs"].update(interference=value))
    refused_file(path, r"interference")
    path = crafted(tmp_path, lambda i: i.update(interference=value))
    refused_file(path, r"interference")


# ------------------------------------------------------------------- F8: echoed values are cut
@pytest.mark.parametrize(
    "argv",
    [
        ["--env", "uav_height_m=" + "x" * 1_000_000],
        ["--env", "ipnn_weights=" + "y" * 1_000_000],
        ["--hyperparams", "gamma=" + "z" * 1_000_000],
        ["--hyperparams", "optimize_memory_usage=" + "w" * 1_000_000],
        ["--env", "x" * 1_000_000 + "=1"],
    ],
    ids=["float field", "path field", "hyperparameter", "bool", "unknown name"],
)
def test_a_million_character_value_gives_a_short_line(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    line = one_line(capsys, ["train", *argv])
    assert "characters)" in line, line


def test_huge_values_in_a_settings_file_give_a_short_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for key, value in [
        ("preset", "p" * 1_000_000),
        ("episodes", "e" * 1_000_000),
        ("env", {"handover_penalty": True}),
        ("env", {"uav_height_m": "h" * 1_000_000}),
        ("eval_seeds", ["s" * 1_000_000]),
    ]:
        settings = tmp_path / "s.json"
        settings.write_text(json.dumps({key: value}))
        one_line(capsys, ["train", "--config", str(settings)])


# ------------------------------------------------------------------- F12: settings that allocate
@pytest.mark.parametrize(
    ("settings", "fragment"),
    [
        ({"policy_kwargs": {"net_arch": [60000, 60000]}}, "more than the 2147483648-byte memory budget"),
        ({"policy_kwargs": {"stream_arch": [20000, 20000]}}, "more than the 2147483648-byte memory budget"),
        ({"policy_kwargs": {"net_arch": [2**21]}}, "layer widths in 1..1048576"),
        ({"policy_kwargs": {"net_arch": [8] * 65}}, "at most 64 layer widths"),
        ({"n_envs": 30000}, "n_envs=30000 is invalid: allowed an integer in 1..256"),
        (
            {"hyperparams": {"batch_size": 200000000}},
            "batch_size=200000000 is invalid: allowed an integer in [1, 65536]",
        ),
        ({"hyperparams": {"n_steps": 10**7}}, "n_steps=10000000 is invalid"),
    ],
)
def test_train_settings_that_allocate_are_bounded(
    tmp_path: Path, settings: dict, fragment: str, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "s.json"
    path.write_text(json.dumps(settings))
    line = one_line(capsys, ["train", "--config", str(path), "--output", str(tmp_path / "m.zip")])
    assert fragment in line, line


def test_n_envs_are_bounded_by_the_episodes_they_hold() -> None:
    big = ReqibaConfig(episode_steps=500, n_interferers=200)  # one episode takes over 1 GiB
    with pytest.raises(ReqibaValueError, match=r"n_envs=2 is invalid: .* allowed n_envs <= 1 for this scenario"):
        make_model(big, preset_name="fast", n_envs=2)


# ------------------------------------------------------------------- F13: configured files are size-limited
PEAK_SCRIPT = """
import resource, sys
from reqiba_sb3.cli.main import main
code = main(sys.argv[1:])
print(code, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // 1024)
"""


def test_a_two_gib_ipnn_weights_file_is_refused_from_its_size(tmp_path: Path) -> None:
    big = tmp_path / "big.safetensors"
    with open(big, "wb") as fh:  # sparse: takes no disk
        fh.truncate(2 * 2**30)
    small = tmp_path / "small.safetensors"
    small.write_bytes(bytes(1000))  # refused too, after being read: the baseline of the same command
    env = {**os.environ, "PYTHONPATH": str(ROOT)}

    def run(argv: list[str]) -> tuple[str, int]:
        out = subprocess.run(
            [sys.executable, "-c", PEAK_SCRIPT, *argv],
            capture_output=True,
            text=True,
            env=env,
            timeout=300,
            check=False,
        )
        code, peak_mb = map(int, out.stdout.split()[-2:])
        lines = out.stderr.strip().splitlines()
        assert code == USAGE_ERROR and len(lines) == 1, out.stderr[-2000:]
        return lines[0], peak_mb

    for command in (["train"], ["evaluate", "--schemes", "closest"]):
        lines, peaks = {}, {}
        for weights in (big, small):
            settings = tmp_path / "received.yml"  # a received --config naming the file
            settings.write_text(f"env:\n  ipnn_weights: {weights}\n")
            lines[weights], peaks[weights] = run([*command, "--config", str(settings)])
        assert str(big) in lines[big] and "is larger than 67108864 bytes" in lines[big], lines[big]
        # reading the 2 GiB file would add ~2 GB over the baseline (torch and the package take 0.5-1.4 GB)
        assert peaks[big] - peaks[small] < 100, f"peak RSS {peaks[big]} MB against {peaks[small]} MB"


@pytest.mark.parametrize("path", ["/proc/self/pagemap", "/dev/zero", "/proc/self/mem"])
def test_special_files_as_ipnn_weights_are_named(path: str, capsys: pytest.CaptureFixture[str]) -> None:
    line = one_line(capsys, ["train", "--env", f"ipnn_weights={path}"])
    assert path in line and ("is a file of" in line or "not a regular file" in line), line


def test_a_fifo_as_a_settings_or_weights_file_does_not_hang(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for argv in (["train", "--config", str(fifo)], ["train", "--env", f"ipnn_weights={fifo}"]):
        assert "is not a regular file" in one_line(capsys, argv)


# ------------------------------------------------------------------- F16: sparse buildings
@pytest.mark.parametrize("density", [0.01, 0.001, 1e-9])
def test_sparse_buildings_are_refused_by_the_config(tmp_path: Path, density: float) -> None:
    with pytest.raises(ReqibaValueError, match=r"building_density_per_km2=.* no building cell .* allowed"):
        ReqibaConfig(building_density_per_km2=density)
    path = crafted(tmp_path, lambda i: i["config"].update(building_density_per_km2=density))
    refused_file(path, r"building_density_per_km2")


def test_the_sparsest_allowed_buildings_reset() -> None:
    from reqiba_sb3.baselines import make_env

    config = ReqibaConfig(building_density_per_km2=(500.0 / ReqibaConfig().area_m) ** 2 * 1.01)
    obs, _ = make_env(config).reset(seed=0)
    assert obs is not None


# ------------------------------------------------------------------- F17: seeds past 2**32
@pytest.mark.parametrize(
    "argv",
    [
        ["train", "--seed", str(2**32)],
        ["train", "--seed", str(2**32 - 1), "--n-envs", "2"],
        ["evaluate", "--schemes", "closest", "--seed", str(2**32 - 1), "--episodes", "2"],
        ["evaluate", "--schemes", "random", "--random-seed", str(2**40)],
    ],
)
def test_seeds_past_two_to_the_32_are_refused(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    line = one_line(capsys, argv)
    assert re.search(r"seed=\d+ is invalid: allowed an integer in 0\.\.\d+", line), line


def test_seeds_past_two_to_the_32_in_the_python_api_and_files(tmp_path: Path) -> None:
    from reqiba_sb3.baselines import BASELINES

    with pytest.raises(ReqibaValueError, match=r"seed=4294967296 is invalid"):
        make_model(TINY_ENV, preset_name="fast", seed=2**32)
    with pytest.raises(ReqibaValueError, match=r"seed=4294967296 is invalid"):
        BASELINES["random"](seed=2**32)
    settings = tmp_path / "s.json"
    settings.write_text(json.dumps({"eval_seeds": [2**32]}))
    with pytest.raises(ReqibaError, match=r"eval_seeds=\[4294967296\] is invalid: allowed a list of integers in"):
        from reqiba_sb3.cli.train import load_settings_file

        load_settings_file(settings)
    path = crafted(tmp_path, lambda i: i["algorithm"]["kwargs"].update(seed=2**40))
    refused_file(path, r"seed")


# ------------------------------------------------------------------- F5: a trained model is never lost
def test_settings_that_cannot_be_saved_are_refused_before_training(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from reqiba_sb3.model_files import archive

    monkeypatch.setattr(archive, "MAX_INFO_BYTES", 1000)  # any reqiba.json is then too large to be read back
    learned = []
    monkeypatch.setattr("reqiba_sb3.DoubleDQN.learn", lambda self, *a, **k: learned.append(1))
    with pytest.raises(ReqibaValueError, match=r"could not be saved and read back; refused before training"):
        train(TINY_ENV, preset_name="fast", episodes=1, output=tmp_path / "m.zip")
    assert not learned and not (tmp_path / "m.zip").exists()


def test_weights_metadata_nested_700_deep_is_refused_before_training(tmp_path: Path) -> None:
    from safetensors.numpy import load, save

    from reqiba_sb3.ipnn.weights import default_weights_path

    blob = default_weights_path().read_bytes()
    header_len = int.from_bytes(blob[:8], "little")
    metadata = json.loads(blob[8 : 8 + header_len])["__metadata__"]
    key = next(iter(metadata))
    deep = "[" * 700 + "]" * 700
    record = json.loads(metadata[key])
    record["deep"] = "__DEEP__"
    metadata[key] = json.dumps(record).replace('"__DEEP__"', deep)
    weights = tmp_path / "deep.safetensors"
    weights.write_bytes(save(load(blob), metadata=metadata))
    with pytest.raises(ReqibaFileError, match=r"deep.safetensors.*nested deeper than can be read"):
        train(TINY_ENV.replace(ipnn_weights=str(weights)), preset_name="fast", episodes=1, output=tmp_path / "m.zip")
    assert not (tmp_path / "m.zip").exists()

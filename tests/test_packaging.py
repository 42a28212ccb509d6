"""What a package index and a fresh install see: the metadata, the README's links, the extras, and the built
wheel installed into a new virtual environment and run from outside the repository."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tomllib
import venv
from pathlib import Path

import pytest

from reqiba_sb3.common.errors import ReqibaExtraError
from reqiba_sb3.common.extras import EXTRAS, require

ROOT = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
REPOSITORY = PROJECT["urls"]["Repository"]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def test_the_readme_links_are_absolute_and_point_at_files_that_exist() -> None:
    links = LINK.findall((ROOT / "README.md").read_text(encoding="utf-8"))
    assert len(links) > 20
    relative = [t for t in links if not re.match(r"^https?://", t)]
    assert relative == [], "relative links break on a package index page"
    ours = {
        f"{REPOSITORY}/blob/main/": "",
        REPOSITORY.replace("https://github.com/", "https://raw.githubusercontent.com/") + "/main/": "",
    }
    checked = 0
    for target in links:
        for prefix in ours:
            if target.startswith(prefix):
                path = target[len(prefix) :].split("#")[0]
                assert (ROOT / path).exists(), f"README links {target}: no file {path} in the repository"
                checked += 1
    assert checked >= 20


def test_the_metadata_names_the_urls_the_license_and_the_extras() -> None:
    assert {"Homepage", "Documentation", "Repository", "Issues", "Changelog"} <= set(PROJECT["urls"])
    assert PROJECT["license"] == "MIT" and PROJECT["license-files"] == ["LICENSE"]
    assert set(EXTRAS) == set(PROJECT["optional-dependencies"])
    assert any(d.startswith("sybil==") for d in PROJECT["optional-dependencies"]["dev"])


def test_a_missing_extra_is_one_line_naming_it(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now fails as if it were not installed
    with pytest.raises(ReqibaExtraError) as err:
        require("ray", "ray", "--backend ray")
    message = str(err.value)
    assert "\n" not in message and "'ray' extra" in message and "pip install 'reqiba-sb3[ray]'" in message
    from reqiba_sb3.cli.main import USER_ERRORS
    from reqiba_sb3.experiments.sweep.backends import make_backend

    with pytest.raises(ReqibaExtraError, match=r"--backend ray needs the 'ray' extra") as err:
        make_backend("ray")
    assert isinstance(err.value, USER_ERRORS)  # reqiba prints it as one line, exit status 2


@pytest.mark.parametrize("module", ["pettingzoo", "supersuit"])
def test_a_fleet_without_the_fleet_extra_is_one_line_naming_it(
    module: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    from reqiba_sb3.cli.main import main

    monkeypatch.setitem(sys.modules, module, None)  # import fails as if it were not installed
    for argv in (
        ["train", "--fleet", "2", "--episodes", "1", "--output", str(tmp_path / "f.zip")],
        ["evaluate", "--fleet", "2", "--episodes", "1", "--out-dir", str(tmp_path)],
    ):
        assert main(argv) == 2
        out, err = capsys.readouterr()
        assert out == "" and err.count("\n") == 1, err
        assert "--fleet needs the 'fleet' extra" in err and "pip install 'reqiba-sb3[fleet]'" in err


def test_the_zoo_entry_without_rl_zoo3_says_which_extra(tmp_path: Path) -> None:
    code = (
        "import sys; sys.modules['rl_zoo3'] = None\nfrom reqiba_sb3.zoo import main\nraise SystemExit(main(['train']))"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, check=False)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.count("\n") == 1 and "needs the 'zoo' extra" in done.stderr, done.stderr


def _site_packages(python: Path) -> Path:
    out = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    )
    return Path(out.stdout.strip())


@pytest.mark.integration
def test_the_built_wheel_installs_into_a_fresh_venv_and_runs_outside_the_repository(tmp_path: Path) -> None:
    """Build the wheel from the committed files, install it (``--no-deps``) into a new venv that sees this
    interpreter's dependencies but not this checkout, and run the entry points from another directory.
    Nothing is downloaded: the build uses this environment's setuptools (``--no-build-isolation``)."""
    listed = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=False)
    if listed.returncode != 0:
        pytest.skip("not a git checkout")
    source = tmp_path / "source"
    for name in filter(None, listed.stdout.decode().split("\0")):
        src = ROOT / name
        dest = source / name
        dest.parent.mkdir(parents=True, exist_ok=True)
        if src.is_symlink():
            dest.symlink_to(os.readlink(src))
        elif src.is_file():
            shutil.copy2(src, dest)
    # Nothing of this checkout may leak in through the environment (PYTHONPATH would show its sources).
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["MPLBACKEND"] = "Agg"
    built = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-w", str(tmp_path / "dist"), "."],
        cwd=source,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    assert built.returncode == 0, built.stdout[-2000:] + built.stderr[-2000:]
    assert "License classifiers are deprecated" not in built.stderr and "project.license" not in built.stderr
    (wheel,) = (tmp_path / "dist").glob("reqiba_sb3-*.whl")

    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=False, system_site_packages=True).create(env_dir)
    python = env_dir / "bin" / "python"
    install = [sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "--no-index", str(wheel)]
    done = subprocess.run(install, env=env, capture_output=True, text=True, check=False)
    assert done.returncode == 0 and "Successfully installed reqiba-sb3" in done.stdout, done.stdout + done.stderr
    # Then the new venv sees this environment's packages (torch, SB3, ...) through a path entry, listed after its
    # own site-packages; the editable install of this checkout is not among them (its .pth is not processed).
    ours = _site_packages(Path(sys.executable))
    (_site_packages(python) / "parent_env.pth").write_text(f"{ours}\n", encoding="utf-8")

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()

    def run(*argv: str) -> str:
        out = subprocess.run(argv, cwd=elsewhere, env=env, capture_output=True, text=True, check=False, timeout=600)
        assert out.returncode == 0, f"{argv}: {out.stdout[-2000:]}{out.stderr[-2000:]}"
        return out.stdout

    where = run(str(python), "-c", "import reqiba_sb3, importlib.metadata as m; print(reqiba_sb3.__file__)")
    assert where.strip().startswith(str(env_dir)), where
    meta = run(str(python), "-c", "import importlib.metadata as m; print(m.metadata('reqiba-sb3'))")
    assert f"Project-URL: Repository, {REPOSITORY}" in meta and "License-Expression: MIT" in meta
    assert "usage: reqiba" in run(str(env_dir / "bin" / "reqiba"), "--help")
    assert "configs" in run(str(python), "-m", "reqiba_sb3.zoo", "--help")
    configs = run(str(python), "-m", "reqiba_sb3.zoo", "configs")
    assert {"dqn.yml", "double_dqn.yml", "double_dqn_fast.yml"} <= {line.split()[0] for line in configs.splitlines()}
    assert all(line.split()[1].startswith(str(env_dir)) for line in configs.splitlines())
    # The shipped IPNN weights load from the installed package (ipnn_only runs the IPNN).
    table = run(str(env_dir / "bin" / "reqiba"), "evaluate", "--schemes", "closest", "ipnn_only", "--episodes", "1")
    assert "| ipnn_only " in table


def test_zoo_conf_takes_a_path_or_the_name_of_a_shipped_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from reqiba_sb3.zoo import CONFIG_DIR, resolve_config, shipped_configs

    assert set(shipped_configs()) == {p.name for p in (ROOT / "zoo_configs").glob("*.yml")}
    monkeypatch.chdir(tmp_path)  # no zoo_configs/ here
    assert resolve_config("double_dqn") == resolve_config("double_dqn.yml") == str(CONFIG_DIR / "double_dqn.yml")
    assert resolve_config("zoo_configs/dqn.yml") == str(CONFIG_DIR / "dqn.yml")  # the repository's spelling
    mine = tmp_path / "dqn.yml"
    mine.write_text("Reqiba-v0: {}\n")
    assert resolve_config("dqn.yml") == "dqn.yml"  # an existing file wins
    assert resolve_config("other/dqn.yml") == "other/dqn.yml"  # another folder is not ours: rl-zoo3 reports it
    assert resolve_config("nope.yml") == "nope.yml"

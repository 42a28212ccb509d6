"""Kills: SIGKILL of ``reqiba sweep --workers 2`` leaves no worker running; a run killed while writing a
table leaves a temporary file that the next run removes; atomic writes give files the permissions
``open`` would, without changing the process umask."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from reqiba_sb3.common.files import atomic_path, remove_stale_temporaries, write_text_atomic

linux_only = pytest.mark.skipif(not Path("/proc/self/stat").is_file(), reason="reads the process table from /proc")

SWEEP = [
    "sweep",
    "height",
    "--values",
    "50",
    "150",
    "--preset",
    "fast",
    "--episodes",
    "400",
    "--last-k",
    "10",
    "--eval-episodes",
    "2",
    "--interference",
    "ipnn",
    "none",
    "--schemes",
    "closest",
    "--hyperparams",
    "batch_size=16",
    "learning_starts=20",
    "buffer_size=500",
    "--env",
    "episode_steps=10",
    "n_interferers=20",
    "--workers",
    "2",
    "--no-tensorboard",
    "--no-plots",
]


def children(pid: int) -> dict[int, str]:
    """Live (non-zombie) processes whose parent is ``pid`` -> their command line."""
    out = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        state, ppid = stat.rsplit(")", 1)[1].split()[:2]
        if int(ppid) == pid and state != "Z":
            out[int(entry.name)] = cmdline
    return out


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.integration
@linux_only
def test_sigkill_of_the_sweep_leaves_no_worker(tmp_path) -> None:
    cmd = [sys.executable, "-m", "reqiba_sb3.cli.main", *SWEEP, "--out-dir", str(tmp_path / "sweep")]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    workers: dict[int, str] = {}
    try:
        deadline = time.monotonic() + 120
        while len(workers) < 2:  # both pool workers started (the resource tracker is a child too)
            assert proc.poll() is None, f"the sweep ended early: {proc.stderr.read()}"
            assert time.monotonic() < deadline, "no worker processes after 120 s"
            workers = {p: c for p, c in children(proc.pid).items() if "spawn_main" in c}
            time.sleep(0.1)
        time.sleep(4.0)  # let them import torch and start training their points
        assert proc.poll() is None, "the sweep finished before it could be killed"
        family = children(proc.pid)
        assert set(workers) <= set(family) and all(alive(p) for p in workers)
    finally:
        proc.send_signal(signal.SIGKILL)  # no clean-up handler runs in the parent
        proc.wait()
        proc.stderr.close()
    # The workers notice the parent's death by polling; on a loaded 2-core machine that took ~16 s.
    deadline = time.monotonic() + 60
    while any(alive(p) for p in family) and time.monotonic() < deadline:
        time.sleep(0.1)
    survivors = {p: c for p, c in family.items() if alive(p)}
    for p in survivors:  # do not leave them running if the test fails
        os.kill(p, signal.SIGKILL)
    assert not survivors, f"processes survived the sweep's SIGKILL: {survivors}"


def test_a_kill_during_table_writing_leaves_nothing_after_the_next_run(tmp_path, kill_while_writing) -> None:
    from reqiba_sb3 import ReqibaConfig
    from reqiba_sb3.experiments import SweepSettings, run_sweeps

    out = tmp_path / "sweep"
    table = out / "height.csv"
    kill_while_writing(table, "scheme,value\nhalf a ta")
    leftovers = [p for p in out.iterdir() if p.name.startswith(".")]
    assert len(leftovers) == 1 and leftovers[0].name.startswith(".height.csv.") and not table.exists()

    settings = SweepSettings(
        base=ReqibaConfig(episode_steps=6, n_interferers=10),
        preset="fast",
        episodes=2,
        last_k=1,
        eval_episodes=1,
        interference=(),
        schemes=("closest",),
        tensorboard=False,
    )
    logs: list[str] = []
    run_sweeps(["height"], values={"height": [50]}, settings=settings, out_dir=out, workers=1, log=logs.append)
    assert not [p for p in out.rglob(".*")]  # the stale temporary is gone, and the run left none
    assert logs[0] == f"removed {leftovers[0]}, left by an interrupted run"
    assert table.read_text().startswith("sweep,parameter,value,protocol,scheme,label")


def test_temporaries_of_live_writers_are_kept(tmp_path) -> None:
    target = tmp_path / "sub" / "model.zip"
    with atomic_path(target) as tmp:
        assert tmp.name.startswith(f".model.zip.{os.getpid()}-") and tmp.suffix == ".zip"
        tmp.write_bytes(b"PK")
        assert remove_stale_temporaries(tmp_path) == [] and tmp.exists()  # this process is alive
    assert target.read_bytes() == b"PK" and sorted(p.name for p in target.parent.iterdir()) == ["model.zip"]
    stranger = tmp_path / ".notes.txt.tmp"  # not one of ours: never touched
    stranger.write_text("x")
    assert remove_stale_temporaries(tmp_path) == [] and stranger.exists()
    assert remove_stale_temporaries(tmp_path / "missing") == []


UMASK_CHECK = """
import os, sys
from reqiba_sb3.common.files import write_text_atomic
os.umask(0o027)
write_text_atomic(sys.argv[1] + "/atomic.txt", "x")
with open(sys.argv[1] + "/plain.txt", "w") as f:
    f.write("x")
print(oct(os.umask(0o027)))
"""


def test_atomic_files_get_the_permissions_of_open(tmp_path) -> None:
    before = os.umask(0o022)
    os.umask(before)
    write_text_atomic(tmp_path / "here.txt", "x")
    after = os.umask(before)
    os.umask(after)
    assert after == before  # the process umask is never changed
    run = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(UMASK_CHECK), str(tmp_path)], capture_output=True, text=True, check=True
    )
    assert run.stdout.strip() == "0o27"
    modes = {name: (tmp_path / name).stat().st_mode & 0o777 for name in ("atomic.txt", "plain.txt")}
    assert modes == {"atomic.txt": 0o640, "plain.txt": 0o640}

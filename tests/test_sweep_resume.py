"""Killing ``reqiba sweep`` midway and rerunning it finishes only the missing points."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

ARGS = [
    "sweep",
    "height",
    "--values",
    "50",
    "150",
    "--preset",
    "fast",
    "--episodes",
    "40",
    "--last-k",
    "10",
    "--eval-episodes",
    "3",
    "--interference",
    "ipnn",
    "none",
    "--schemes",
    "closest",
    "optimum",
    "--hyperparams",
    "batch_size=16",
    "learning_starts=20",
    "buffer_size=500",
    "--env",
    "episode_steps=10",
    "n_interferers=20",
    "--workers",
    "1",
    "--no-tensorboard",
    "--no-models",
]
N_POINTS = 2 * (2 + 1 + 1)  # values x (2 trainings + online baselines + held-out baselines)


def point_files(out: Path) -> dict[str, Path]:
    root = out / "points"
    if not root.is_dir():
        return {}
    # finished points only: atomic writes' temporaries (".<name>.<pid>-<tag>.tmp.json") start with a dot
    return {str(p.relative_to(root).with_suffix("")): p for p in root.rglob("*.json") if not p.name.startswith(".")}


@pytest.mark.integration
def test_killed_sweep_resumes(tmp_path) -> None:
    out = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "reqiba_sb3.cli.main", *ARGS, "--out-dir", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    try:
        while not point_files(out):
            assert proc.poll() is None, f"the sweep ended before writing a point: {proc.stderr.read()}"
            assert time.monotonic() < deadline, "no point file after 120 s"
            time.sleep(0.02)
    finally:
        proc.kill()  # SIGKILL: no clean-up handler runs
        proc.wait()
    done = point_files(out)
    assert 1 <= len(done) < N_POINTS
    before = {name: (p.stat().st_mtime_ns, p.read_bytes()) for name, p in done.items()}

    rerun = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False)
    assert rerun.returncode == 0, rerun.stderr
    lines = rerun.stdout.splitlines()
    assert lines[0].startswith("Sweeping height: ")  # the budget line comes first
    lines = lines[1:]
    assert lines[0] == f"skipping {len(done)} finished point(s):"
    assert {line.strip() for line in lines[1 : 1 + len(done)]} == set(done)
    finished_now = {line.split()[2] for line in lines if line.startswith("[") and " finished " in line}
    after = point_files(out)
    assert len(after) == N_POINTS and finished_now == set(after) - set(done)  # only the missing points ran
    for name, (mtime, blob) in before.items():  # finished files were not rewritten
        assert after[name].stat().st_mtime_ns == mtime and after[name].read_bytes() == blob
    assert f"{N_POINTS - len(done)} point(s) computed, {len(done)} reused" in rerun.stdout
    csv_lines = (out / "height.csv").read_text().splitlines()
    assert len(csv_lines) == 1 + 2 * 2 * 4  # header + values x protocols x (2 learned + 2 baselines)

"""The learned agents of ``reqiba demo`` and the small trained models shipped for them.

:data:`DEMO_AGENTS` lists what the demo trains and compares; add a :class:`DemoAgent` to add a row to
both of its tables (the shipped model's and the freshly trained one's). Each agent has a shipped model
in ``reqiba_sb3/data/`` (:data:`SHIPPED_DIR`), so the demo prints a first comparison before it trains:

- ``demo_<name>.zip``: a model file of :mod:`reqiba_sb3.model_files` holding only the entries the safe
  loader reads (``reqiba.json`` and the safetensors tensors; none of SB3's pickled entries), so
  :func:`~reqiba_sb3.model_files.load_model` reads it and ``DoubleDQN.load`` cannot;
- ``demo_<name>.json``: its provenance: the command that regenerates it, the equivalent ``reqiba train``
  command, preset, seed, episodes, the scenario, the git commit and versions it was trained with, the
  training time and the file's sha256 (checked when the demo loads it).

Regenerate them (nothing is downloaded; the same call the demo makes to train, so the demo's freshly
trained models are these again)::

    python -m reqiba_sb3.cli.demo_models [--agents NAME ...] [--out-dir reqiba_sb3/data] [--episodes N]

The settings (preset ``fast``, seed 0, 500 episodes) are ours: the demo's defaults.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import platform
import subprocess
import tempfile
import time
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from reqiba_sb3 import __version__
from reqiba_sb3.common.checks import check_int
from reqiba_sb3.common.errors import ReqibaFileError
from reqiba_sb3.common.file_reading import MAX_JSON_BYTES, parse_json, read_bytes
from reqiba_sb3.common.files import atomic_write, write_text_atomic
from reqiba_sb3.config import CandidateRule, ReqibaConfig
from reqiba_sb3.config.variants import learned_label
from reqiba_sb3.model_files import INFO_ENTRY, TENSORS_ENTRY, WEIGHTS_ENTRY_DIR
from reqiba_sb3.training import train

if TYPE_CHECKING:  # imports torch: imported when a model is trained
    from reqiba_sb3.training import TrainResult

#: Where the shipped demo models are (package data).
SHIPPED_DIR = Path(__file__).resolve().parents[2] / "data"
#: Settings of the shipped models (ours: the demo's defaults).
SHIPPED_PRESET = "fast"
SHIPPED_SEED = 0
#: The command that regenerates the shipped models.
REGENERATE_COMMAND = "python -m reqiba_sb3.cli.demo_models"
#: Format of the provenance files.
PROVENANCE_FORMAT = "reqiba-sb3 demo model provenance"
_ROOT = Path(__file__).resolve().parents[3]
#: Keys every provenance file has (:func:`provenance_line` prints them).
_PROVENANCE_KEYS = ("preset", "seed", "episodes", "command", "git_commit", "sha256")
#: Zip entries a shipped model keeps: what :func:`~reqiba_sb3.model_files.load_model` reads.
_SAFE_PREFIXES = (INFO_ENTRY, TENSORS_ENTRY, WEIGHTS_ENTRY_DIR)


@dataclasses.dataclass(frozen=True)
class DemoAgent:
    """A learned agent of the demo: how to build its scenario and train it.

    :param name: file stem of its models (``<out-dir>/<name>.zip``, ``reqiba_sb3/data/demo_<name>.zip``).
    :param env: the scenario fields it changes from the paper's defaults (Table I).
    :param interference: the features extractor's interference mode (``"ipnn"``: REQIBA).
    :param preset: its training preset; None: the demo's ``--preset`` (the shipped model: ``fast``).
    :param hyperparams: hyperparameters over the preset's.
    :param label: its name in the tables; None: :func:`~reqiba_sb3.config.variants.learned_label`.
    """

    name: str
    env: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    interference: str = "ipnn"
    preset: str | None = None
    hyperparams: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    label: str | None = None

    @property
    def config(self) -> ReqibaConfig:
        """Its scenario: the paper's defaults with :attr:`env`."""
        return ReqibaConfig.paper().replace(**dict(self.env))

    @property
    def title(self) -> str:
        """Its name in result tables."""
        return self.label or learned_label(self.interference, self.config.candidate_rule)

    def train_command(self, preset: str, seed: int, episodes: int | None) -> str:
        """The ``reqiba train`` command of the same training run."""
        parts = [f"reqiba train --preset {self.preset or preset} --seed {seed}"]
        if episodes is not None:
            parts.append(f"--episodes {episodes}")
        if self.interference != "ipnn":
            parts.append(f"--interference {self.interference}")
        parts += [f"--env {k}={v}" for k, v in self.env.items()]
        if self.hyperparams:
            parts.append("--hyperparams " + " ".join(f"{k}={v}" for k, v in self.hyperparams.items()))
        return " ".join(parts)

    def train(
        self,
        preset: str,
        seed: int,
        episodes: int | None,
        *,
        output: str | Path,
        tensorboard_log: str | Path | None = None,
        progress_bar: bool = False,
    ) -> TrainResult:
        """Train it (:func:`reqiba_sb3.training.train`) and save the model to ``output``.

        :param preset: the preset when the agent has none of its own (:attr:`preset`).
        :param seed: the training seed.
        :param episodes: training episodes (None: the preset's).
        :param output: the model file.
        :param tensorboard_log: TensorBoard folder (None: no logs); the run is named :attr:`name`.
        :param progress_bar: show the training's progress.
        """

        return train(
            self.config,
            episodes=episodes,
            preset_name=self.preset or preset,
            interference=self.interference,
            seed=seed,
            tensorboard_log=tensorboard_log,
            tb_log_name=self.name,
            output=output,
            overrides=dict(self.hyperparams) or None,
            progress_bar=progress_bar,
        )


#: What the demo trains and compares, in table order (the paper's REQIBA, then ours over the
#: predicted-SINR candidates, docs/model.md section 11, with the paper's discount factor 0.1, then the
#: recommended agent: REQIBA with look-ahead, the ``lookahead`` preset, docs/lookahead.md).
DEMO_AGENTS: tuple[DemoAgent, ...] = (
    DemoAgent("reqiba"),
    DemoAgent("reqiba_predicted_sinr", env={"candidate_rule": CandidateRule.PREDICTED_SINR}),
    DemoAgent(
        "reqiba_lookahead", env={"lookahead_steps": 8, "candidate_rule": CandidateRule.LOOKAHEAD}, preset="lookahead"
    ),
)


def shipped_model_path(agent: DemoAgent, directory: str | Path = SHIPPED_DIR) -> Path:
    """The shipped model file of ``agent``."""
    return Path(directory) / f"demo_{agent.name}.zip"


def provenance_path(agent: DemoAgent, directory: str | Path = SHIPPED_DIR) -> Path:
    """The provenance file of ``agent``'s shipped model."""
    return Path(directory) / f"demo_{agent.name}.json"


def read_provenance(agent: DemoAgent, directory: str | Path = SHIPPED_DIR) -> dict[str, Any]:
    """The provenance of ``agent``'s shipped model, checked against the model file (its sha256).

    :raises ReqibaFileError: a file is missing, not this format, or the model does not match it.
    """
    path, model = provenance_path(agent, directory), shipped_model_path(agent, directory)
    try:
        record = parse_json(read_bytes(path, MAX_JSON_BYTES, "provenance file"), f"provenance file {path}")
        blob = model.read_bytes()
    except (OSError, ValueError) as err:
        raise ReqibaFileError(
            f"shipped demo model of {agent.name!r}: {err}; regenerate it with {REGENERATE_COMMAND}"
        ) from None
    if not isinstance(record, dict) or record.get("format") != PROVENANCE_FORMAT:
        raise ReqibaFileError(f"{path}: not a {PROVENANCE_FORMAT!r} file; regenerate it with {REGENERATE_COMMAND}")
    missing = [key for key in _PROVENANCE_KEYS if key not in record]
    if missing:
        raise ReqibaFileError(f"{path} lacks {missing}; regenerate it with {REGENERATE_COMMAND}")
    if hashlib.sha256(blob).hexdigest() != record.get("sha256"):
        raise ReqibaFileError(
            f"{model} does not match the sha256 of {path.name}: the file changed; regenerate both with "
            f"{REGENERATE_COMMAND}"
        )
    return record


def provenance_line(record: Mapping[str, Any]) -> str:
    """One line saying where a shipped model comes from."""
    commit = str(record.get("git_commit", "unknown"))[:12]
    return (
        f"preset {record['preset']!r}, seed {record['seed']}, {record['episodes']} training episodes, "
        f"commit {commit}{' (modified tree)' if record.get('git_dirty') else ''}; regenerate: {record['command']}"
    )


def write_safe_copy(source: str | Path, target: str | Path) -> Path:
    """Copy the entries of a model file that the safe loader reads (``reqiba.json``, the tensors, embedded
    IPNN weights) into a new zip, atomically, with fixed timestamps (same entries, same bytes).

    :param source: a model file written by :func:`~reqiba_sb3.model_files.save_model`.
    :param target: the new file.
    """

    def write(tmp: str) -> None:
        with zipfile.ZipFile(source) as src, zipfile.ZipFile(tmp, "w") as dst:
            for name in sorted(n for n in src.namelist() if n.startswith(_SAFE_PREFIXES)):
                info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_DEFLATED
                dst.writestr(info, src.read(name))

    return atomic_write(target, write)


def regenerate(
    agents: Sequence[DemoAgent] = DEMO_AGENTS,
    out_dir: str | Path = SHIPPED_DIR,
    *,
    episodes: int | None = None,
    preset: str = SHIPPED_PRESET,
    seed: int = SHIPPED_SEED,
) -> list[Path]:
    """Train every agent as the demo does and write its shipped model and provenance into ``out_dir``
    (the full model file is written to a temporary folder first, then cut to the safe entries).

    :param episodes: training episodes (None: the preset's).
    :return: the shipped model files written.
    """
    check_int("episodes", episodes, 1, allow_none=True)
    version = _code_version()  # of the code as it is when the training starts
    written = []
    for agent in agents:
        start = time.perf_counter()
        with tempfile.TemporaryDirectory(prefix="reqiba-demo-model-") as work:
            result = agent.train(preset, seed, episodes, output=Path(work) / f"{agent.name}.zip")
            assert result.model_path is not None
            target = write_safe_copy(result.model_path, shipped_model_path(agent, out_dir))
        seconds = time.perf_counter() - start
        blob = target.read_bytes()
        record = {
            "format": PROVENANCE_FORMAT,
            "agent": agent.name,
            "label": agent.title,
            "command": f"{REGENERATE_COMMAND} --agents {agent.name}"
            + (f" --episodes {episodes}" if episodes is not None else ""),
            "train_command": agent.train_command(preset, seed, episodes),
            "preset": agent.preset or preset,
            "seed": seed,
            "episodes": len(result.episodes),
            "scenario": {"base": "ReqibaConfig.paper() (Table I)", **dict(agent.env)},
            "hyperparams": dict(agent.hyperparams),
            "interference": agent.interference,
            **version,
            "train_seconds": round(seconds, 1),
            "sha256": hashlib.sha256(blob).hexdigest(),
            "bytes": len(blob),
        }
        write_text_atomic(provenance_path(agent, out_dir), json.dumps(record, indent=1) + "\n")
        written.append(target)
        print(f"{agent.name}: {len(result.episodes)} episodes in {seconds:.0f} s -> {target} ({len(blob)} bytes)")
    return written


def _code_version() -> dict[str, Any]:
    """The git commit of the code (and whether the tree had changes), the package and library versions."""
    # Imported where used: SB3 and torch, which importing this module must not (``reqiba demo`` reads the
    # shipped models' provenance without torch).
    import stable_baselines3
    import torch

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(["git", *args], cwd=_ROOT, capture_output=True, text=True, timeout=30, check=True)
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout.strip()

    commit = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no") if commit else None
    return {
        "git_commit": commit or "unknown (not a git checkout)",
        "git_dirty": bool(status),
        "reqiba_sb3": __version__,
        "torch": torch.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "python": platform.python_version(),
    }

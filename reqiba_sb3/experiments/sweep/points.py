"""Sweep points: what determines one (:class:`PointSpec`), how the points of a scenario are planned
(:func:`plan_points`) and how a worker computes one (:func:`run_point`).

A sweep is cut into independent *points*; the hash in a point's file name is over everything that
determines its result, and points are keyed by their scenario, not by the sweep, so the Table I
point shared by all sweeps is computed once. The kinds:

- ``train`` (value x learned variant x seed): trains a :class:`~reqiba_sb3.algorithms.DoubleDQN` with
  :func:`reqiba_sb3.training.train` and keeps every training episode's summary (the *online*
  protocol of the paper: the mean over the last ``last_k`` of ``episodes`` training episodes, with
  exploration still on), then evaluates the greedy policy on the held-out seeds (the *held-out*
  protocol). It also returns the model file and TensorBoard logs (training curves and an HParams
  session of the point's hyperparameters and final metrics). A learned variant is an interference
  mode and the candidate rule it trains under (:class:`~reqiba_sb3.experiments.sweep.settings.SweepSettings`);
  its point's scenario is the value's config with that ``candidate_rule``.
- ``baselines_online`` (value x seed): every baseline and the optimum on the very training
  episodes of that seed, rebuilt by :func:`training_episodes` (the training env's scenario
  sequence depends on its seed only, not on the agent's actions).
- ``baselines_heldout`` (value): every baseline and the optimum on the held-out seeds.

Baseline points are planned once per candidate rule of the sweep (the scenario's and those of its
learned variants), on the value's config with that rule: the episodes of two rules are the same
worlds, but the initial association (a random candidate of step 0) may differ, so each learned
variant is compared with baselines played on its own config's episodes.

Points seed everything they use, so every backend gives identical results.
"""

from __future__ import annotations

import hashlib
import json
import math
import tempfile
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from reqiba_sb3.baselines import Closest, Episode, Optimum
from reqiba_sb3.baselines.base import make_env
from reqiba_sb3.common.process import limit_torch_threads
from reqiba_sb3.config import CandidateRule, ReqibaConfig
from reqiba_sb3.config.variants import learned_scheme
from reqiba_sb3.evaluation.models import ModelScheme
from reqiba_sb3.evaluation.runner import METRIC_FIELDS, evaluate_episode, evaluate_schemes
from reqiba_sb3.evaluation.schemes import make_schemes
from reqiba_sb3.evaluation.statistics import summarise
from reqiba_sb3.experiments.sweep.definitions import SWEEPS, format_value
from reqiba_sb3.experiments.sweep.settings import SweepSettings
from reqiba_sb3.training import save_model, train
from reqiba_sb3.training.presets import PRESETS

#: Fields of a per-episode record in point files: the scheme (a baseline's registry name or a learned
#: variant's :func:`~reqiba_sb3.config.variants.learned_scheme` id), the protocol, the ``candidate_rule`` of the
#: config the episode was played on, the training seed (None for held-out baselines), the episode (its
#: training-episode index online, its reset seed held out), the episode's
#: :data:`~reqiba_sb3.evaluation.runner.METRIC_FIELDS`, and the closest-BS throughput and the optimum's
#: (NaN where the point does not compute it) on the same episode.
POINT_RECORD_FIELDS: tuple[str, ...] = (
    "scheme",
    "protocol",
    "candidate_rule",
    "train_seed",
    "episode",
    *METRIC_FIELDS,
    "closest_throughput",
    "optimum_throughput",
)
POINT_KINDS = ("train", "baselines_online", "baselines_heldout")
_FORMAT = 2


@dataclass(frozen=True)
class PointSpec:
    """Everything that determines one point's result (hashed into its file name).

    :param kind: "train", "baselines_online" or "baselines_heldout".
    :param config: the scenario (``ReqibaConfig.to_dict()``).
    :param params: the kind's other inputs (seed, interference, budgets, schemes, ...), JSON values.
    """

    kind: str
    config: dict[str, Any]
    params: dict[str, Any]

    def identity(self) -> dict[str, Any]:
        """JSON-serialisable identity (what the hash covers)."""
        return {"format": _FORMAT, "kind": self.kind, "config": self.config, "params": self.params}

    @property
    def digest(self) -> str:
        """First 10 hex digits of the SHA-256 of :meth:`identity`."""
        text = json.dumps(self.identity(), sort_keys=True, allow_nan=False)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()[:10]

    @property
    def group(self) -> str:
        """Directory of the points of this scenario: its fields that differ from Table I."""
        return config_dirname(self.config)

    @property
    def stem(self) -> str:
        """File stem, e.g. ``train_ipnn_seed0_1a2b3c4d5e``."""
        p = self.params
        if self.kind == "train":
            head = f"train_{p['interference']}_seed{p['seed']}"
        elif self.kind == "baselines_online":
            head = f"baselines_online_seed{p['seed']}"
        else:
            head = "baselines_heldout"
        return f"{head}_{self.digest}"

    @property
    def name(self) -> str:
        """``<group>/<stem>``: how logs name the point."""
        return f"{self.group}/{self.stem}"

    def expected_records(self) -> dict[str, int]:
        """Protocol -> number of records the point's result holds (every point has a fixed number)."""
        p = self.params
        if self.kind == "train":
            return {"online": p["episodes"], "heldout": p["eval_episodes"]}
        if self.kind == "baselines_online":
            return {"online": p["last_k"] * len(p["schemes"]), "heldout": 0}
        return {"online": 0, "heldout": p["eval_episodes"] * len(p["schemes"])}


@dataclass(frozen=True)
class PointOptions:
    """How a point reports (not part of its identity: changing them does not redo finished points).

    :param tensorboard: write TensorBoard logs.
    :param save_model: return the trained model file.
    :param last_k: episodes the HParams summary's online metrics average over.
    """

    tensorboard: bool = True
    save_model: bool = True
    last_k: int = 1


@dataclass
class PointOutput:
    """What a worker returns: per-episode records, files to write (path relative to the sweep's output
    directory -> bytes) and its run time (s)."""

    spec: PointSpec
    records: list[dict[str, Any]]
    files: dict[str, bytes] = field(default_factory=dict)
    seconds: float = 0.0


def config_dirname(config: Mapping[str, Any]) -> str:
    """Readable directory name of a scenario: ``field=value`` of the fields that differ from Table I
    joined by commas (``table1`` if none; a hash if the name would be long)."""
    default = ReqibaConfig().to_dict()
    parts = [f"{k}={format_value(v)}" for k, v in sorted(config.items()) if default.get(k) != v]
    name = ",".join(parts) or "table1"
    if len(name) > 120:
        name = "config-" + hashlib.sha256(json.dumps(dict(config), sort_keys=True).encode()).hexdigest()[:12]
    return name


def plan_points(config: ReqibaConfig, settings: SweepSettings) -> list[PointSpec]:
    """The points of one scenario: training (learned variant x its seeds), then per candidate rule of the
    sweep online baselines (per seed of that rule's variants) and held-out baselines; longest first.

    :param config: the value's scenario (its ``candidate_rule`` is the scenario's rule).
    :param settings: the sweep's budgets and schemes.
    """
    held = {"eval_seed": settings.eval_seed, "eval_episodes": settings.eval_episodes}
    schemes = {
        "schemes": list(settings.schemes or ()),
        "prior_weights": settings.prior_weights,
        "random_seed": settings.random_seed,
    }
    budget = {"preset": settings.preset, "episodes": settings.episodes, "overrides": dict(settings.overrides)}
    points = [
        PointSpec(
            "train",
            config.replace(candidate_rule=rule).to_dict(),
            {"interference": mode, "seed": seed, **budget, **held},
        )
        for mode, rule in settings.learned
        for seed in settings.seeds_of((mode, rule))
    ]
    if settings.schemes:
        for rule in dict.fromkeys([config.candidate_rule, *(r for _, r in settings.learned)]):
            cfg = config.replace(candidate_rule=rule).to_dict()
            points += [
                PointSpec(
                    "baselines_online",
                    cfg,
                    {"seed": seed, "episodes": settings.episodes, "last_k": settings.last_k, **schemes},
                )
                for seed in settings.online_seeds(rule)
            ]
            if settings.eval_episodes:
                points.append(PointSpec("baselines_heldout", cfg, {**held, **schemes}))
    return points


def training_episodes(config: ReqibaConfig, seed: int, indices: Iterable[int]) -> Iterator[Episode]:
    """The episodes a training run seeded ``seed`` plays (one env), for the given episode indices.

    SB3 resets its (single) training env once with ``seed`` and then without a seed after every
    episode; the env draws each scenario and initial association at reset only, never while
    stepping, so a fresh env reset the same way gives the same sequence whatever the agent did
    (``tests/test_sweep_episodes.py`` checks it against a real training run).

    :param config: the training scenario.
    :param seed: the training seed (``train(seed=...)``).
    :param indices: training-episode indices (0-based) to yield, in increasing order.
    :return: :class:`Episode` objects whose ``seed`` is the episode index (it seeds the ``random``
        baseline); their ``env`` cannot :meth:`~Episode.reset` to them, so only non-stepping
        schemes can play them.
    """
    wanted = sorted({int(i) for i in indices})
    if wanted and wanted[0] < 0:
        raise ValueError(f"indices must be >= 0, got {wanted[0]}")
    env = make_env(config)
    try:
        for k in range(wanted[-1] + 1 if wanted else 0):
            env.reset(seed=seed if k == 0 else None)
            if k in wanted:
                assert env.scenario is not None  # reset() built it
                yield Episode(env.scenario, int(env.initial_bs), k, env, given_scenario=True)
    finally:
        env.close()


def run_point(spec: PointSpec, options: PointOptions | None = None) -> PointOutput:
    """Compute one point (pure: it writes only into a temporary directory, whose files it returns).

    :param spec: the point.
    :param options: reporting options.
    """
    options = options or PointOptions()
    start = time.perf_counter()
    config = ReqibaConfig.from_dict(spec.config)
    if spec.kind == "train":
        out = _run_train(spec, config, options)
    elif spec.kind == "baselines_online":
        out = _run_baselines_online(spec, config)
    elif spec.kind == "baselines_heldout":
        out = _run_baselines_heldout(spec, config)
    else:
        raise ValueError(f"kind={spec.kind!r} is unknown: allowed {list(POINT_KINDS)}")
    out.seconds = time.perf_counter() - start
    return out


def run_point_task(task: tuple[PointSpec, PointOptions]) -> PointOutput:
    """Backend entry point (one picklable argument): :func:`run_point` of ``(spec, options)``.

    :param task: the point and its reporting options.
    """
    return run_point(*task)


def _schemes(params: Mapping[str, Any]) -> list[Any]:
    return make_schemes(params["schemes"], prior_weights=params["prior_weights"], random_seed=params["random_seed"])


def _record(
    rec: Mapping[str, Any], protocol: str, rule: CandidateRule, train_seed: int | None, episode: int, scheme: str
) -> dict[str, Any]:
    """A :data:`POINT_RECORD_FIELDS` dict from an evaluation record or an env episode summary."""
    return {
        "scheme": scheme,
        "protocol": protocol,
        "candidate_rule": rule.value,  # records are plain data (point files)
        "train_seed": train_seed,
        "episode": int(episode),
        **{k: float(rec[k]) for k in METRIC_FIELDS},
        "closest_throughput": float(rec["closest_throughput"]),
        "optimum_throughput": float(rec.get("optimum_throughput", math.nan)),
    }


def _run_train(spec: PointSpec, config: ReqibaConfig, options: PointOptions) -> PointOutput:
    p = spec.params
    rule = config.candidate_rule
    scheme = learned_scheme(p["interference"], rule)
    files: dict[str, bytes] = {}
    with tempfile.TemporaryDirectory(prefix="reqiba-point-") as tmp:
        tb_dir = Path(tmp) / "tb" if options.tensorboard else None
        result = train(
            config,
            episodes=p["episodes"],
            preset_name=p["preset"],
            interference=p["interference"],
            seed=p["seed"],
            tensorboard_log=tb_dir,
            tb_log_name="train",
            overrides=dict(p["overrides"]),
            torch_threads=1,
        )
        if len(result.episodes) != p["episodes"]:
            raise RuntimeError(
                f"{spec.name}: training recorded {len(result.episodes)} episodes, expected {p['episodes']}"
            )
        records = [_record(s, "online", rule, p["seed"], k, scheme) for k, s in enumerate(result.episodes)]
        if p["eval_episodes"]:
            seeds = range(p["eval_seed"], p["eval_seed"] + p["eval_episodes"])
            ev = evaluate_schemes(config, {scheme: ModelScheme(result.model, scheme)}, seeds, torch_threads=1)
            records += [_record(r, "heldout", rule, p["seed"], r["seed"], scheme) for r in ev.records]
        if tb_dir is not None:
            _write_hparams(tb_dir, spec, records, options.last_k)
            files.update(_collect(tb_dir, f"tensorboard/{spec.group}/{spec.stem}"))
        if options.save_model:
            path = save_model(result.model, Path(tmp) / "model.zip")
            files[f"models/{spec.group}/{spec.stem}.zip"] = path.read_bytes()
    return PointOutput(spec, records, files)


def _run_baselines_online(spec: PointSpec, config: ReqibaConfig) -> PointOutput:
    p = spec.params
    schemes = _schemes(p)
    best = next((s for s in schemes if isinstance(s, Optimum)), None) or Optimum()
    indices = range(p["episodes"] - p["last_k"], p["episodes"])
    records = []
    with limit_torch_threads(1):
        for episode in training_episodes(config, p["seed"], indices):
            for r in evaluate_episode(episode, schemes, Closest(), best):
                records.append(_record(r, "online", config.candidate_rule, p["seed"], episode.seed, r["scheme"]))
    return PointOutput(spec, records)


def _run_baselines_heldout(spec: PointSpec, config: ReqibaConfig) -> PointOutput:
    p = spec.params
    seeds = range(p["eval_seed"], p["eval_seed"] + p["eval_episodes"])
    ev = evaluate_schemes(config, _schemes(p), seeds, optimum=True, torch_threads=1)
    rule = config.candidate_rule
    return PointOutput(spec, [_record(r, "heldout", rule, None, r["seed"], r["scheme"]) for r in ev.records])


def _collect(root: Path, prefix: str) -> dict[str, bytes]:
    files = sorted(f for f in root.rglob("*") if f.is_file())
    return {f"{prefix}/{f.relative_to(root).as_posix()}": f.read_bytes() for f in files}


#: Swept fields and the candidate rule, always listed in the HParams table (so any sweep's points can be
#: filtered there).
_HPARAM_FIELDS = (*(d.field for d in SWEEPS.values()), "candidate_rule")
_HPARAM_KEYS = ("learning_rate", "gamma", "batch_size", "buffer_size", "train_freq", "exploration_decay")


def _write_hparams(tb_dir: Path, spec: PointSpec, records: Sequence[Mapping[str, Any]], last_k: int) -> None:
    """An HParams session (TensorBoard's HParams tab) with the point's hyperparameters and final metrics."""
    # Imported where used: torch (and TensorBoard's writer), which importing this module must not: a sweep
    # is planned and resumed without torch (the torch-free import).
    from torch.utils.tensorboard import SummaryWriter
    from torch.utils.tensorboard.summary import hparams

    p = spec.params
    algo = PRESETS[p["preset"]].hyperparams_with(p["overrides"])  # the point's preset and overrides, checked
    hp: dict[str, Any] = {k: spec.config[k] for k in _HPARAM_FIELDS}
    hp.update(interference=p["interference"], seed=p["seed"], preset=p["preset"], episodes=p["episodes"])
    hp.update({k: algo[k] for k in _HPARAM_KEYS if isinstance(algo.get(k), int | float | str | bool)})
    metrics: dict[str, float] = {}
    online = [r for r in records if r["protocol"] == "online"][-last_k:]
    for protocol, recs in (("online", online), ("heldout", [r for r in records if r["protocol"] == "heldout"])):
        if not recs:
            continue
        stats = summarise([recs], n_resamples=1)  # the point estimates only (the HParams tab shows no CI)
        for key in (
            "throughput_mean",
            "fraction_of_optimum_ratio_of_means",
            "handover_rate_per_min_mean",
            "normalised_throughput_ratio_of_means",
            "normalised_throughput_median_of_ratios",
            "normalised_throughput_mean_of_ratios",
        ):
            if math.isfinite(stats[key]):
                metrics[f"{protocol}/{key}"] = float(stats[key])
    with SummaryWriter(log_dir=str(tb_dir)) as writer:
        for summary in hparams(hp, metrics):
            writer.file_writer.add_summary(summary)
        for tag, value in metrics.items():
            writer.add_scalar(tag, value, p["episodes"])

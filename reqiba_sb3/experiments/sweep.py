"""The paper's parameter sweeps (Figs. 3-15): train REQIBA and its ablations at every value, score
every baseline on the same episodes, write CSV, Markdown and PNG plots; resumable point by point.

**Points.** A sweep is cut into independent *points*, each written atomically to its own JSON
file as soon as it finishes (``<out_dir>/points/<config>/<kind>..._<hash>.json``, the hash is over
everything that determines the point's result); a rerun loads finished points instead of redoing
them. Points are keyed by their scenario, not by the sweep, so the Table I point shared by all
sweeps is computed once. The kinds:

- ``train`` (value x variant x seed): trains a :class:`~reqiba_sb3.algorithms.DoubleDQN` with
  :func:`reqiba_sb3.training.train` and keeps every training episode's summary (the *online*
  protocol of the paper: the mean over the last ``last_k`` of ``episodes`` training episodes, with
  exploration still on), then evaluates the greedy policy on the held-out seeds (the *held-out*
  protocol). It also returns the model file and TensorBoard logs (training curves and an HParams
  session of the point's hyperparameters and final metrics).
- ``baselines_online`` (value x seed): every baseline and the optimum on the very training
  episodes of that seed, rebuilt by :func:`training_episodes` (the training env's scenario
  sequence depends on its seed only, not on the agent's actions).
- ``baselines_heldout`` (value): every baseline and the optimum on the held-out seeds.

**Metrics** (per value x scheme x protocol, :data:`ROW_COLUMNS`): the SPEC's normalised
throughput (mean over episodes of scheme / reference on the same episode, reference = closest BS
unless chosen otherwise) with its 95% CI and median, the ratio of mean throughputs, handover rate
per minute, fraction of the optimum, mean throughput.

Points run on a :mod:`~reqiba_sb3.experiments.backends` backend; they seed everything they use,
so every backend gives identical results.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import math
import os
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from reqiba_sb3.baselines import BASELINES, Closest, Episode, Optimum, available_baselines, make_baseline
from reqiba_sb3.baselines.base import make_env
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.evaluation.metrics import mean_ci
from reqiba_sb3.evaluation.runner import DEFAULT_SEED, _evaluate_episode, evaluate_schemes, resolve_schemes
from reqiba_sb3.evaluation.tables import fmt, markdown_table, write_csv_atomic
from reqiba_sb3.experiments.backends import Backend, make_backend
from reqiba_sb3.files import atomic_write, write_text_atomic
from reqiba_sb3.threads import torch_threads
from reqiba_sb3.training.presets import PRESETS, preset

# ---------------------------------------------------------------------- the sweeps


@dataclass(frozen=True)
class SweepDefinition:
    """One of the paper's sweeps: a :class:`ReqibaConfig` field varied over a list of values.

    :param name: sweep name on the command line.
    :param field: the ``ReqibaConfig`` field varied.
    :param label: axis label (with units).
    :param values: default values (those of the paper's figure).
    :param paper_range: range the paper tests, (low, high), in the field's units.
    :param figures: the paper's figures it reproduces.
    """

    name: str
    field: str
    label: str
    values: tuple[float, ...]
    paper_range: tuple[float, float]
    figures: str


#: Sweep name -> definition (paper Sections VI-VII).
SWEEPS: dict[str, SweepDefinition] = {
    d.name: d
    for d in (
        SweepDefinition(
            "height", "uav_height_m", "UAV height γ (m)", (20, 50, 100, 150, 200), (20, 200),
            "Figs. 3-6 (Figs. 3-4: --reference prior_supervised)",
        ),
        SweepDefinition(
            "bs_density", "bs_density_per_km2", "BS density λ (BS/km²)", (1, 2.5, 5, 7.5, 10), (1, 10), "Figs. 7-8"
        ),
        SweepDefinition(
            "building_density", "building_density_per_km2", "building density β (buildings/km²)",
            (100, 300, 500, 750, 1000), (100, 1000), "Figs. 9-10",
        ),
        SweepDefinition(
            "beamwidth", "beamwidth_deg", "UAV beamwidth ω (°)", (30, 45, 60, 75, 90), (30, 90), "Figs. 11-12"
        ),
        SweepDefinition(
            "handover_penalty", "handover_penalty", "handover penalty τ", (0, 0.25, 0.5, 0.75, 1), (0, 1), "Figs. 13-14"
        ),
        SweepDefinition(
            "turn_probability", "turn_probability", "turn probability per step", (0, 0.25, 0.5, 0.75, 1), (0, 1),
            "Fig. 15",
        ),
    )
}

#: Scheme id of a trained variant (interference input of the extractor) in result tables.
LEARNED_SCHEMES: dict[str, str] = {"ipnn": "ddqn_ipnn", "none": "ddqn_none", "raw": "ddqn_raw"}
#: Display names (the paper's where it has one).
SCHEME_LABELS: dict[str, str] = {
    "ddqn_ipnn": "IPNN+DDQN",
    "ddqn_none": "DDQN (No Int.)",
    "ddqn_raw": "DDQN (With Int.)",
    "closest": "Closest BS",
    "omni_sinr": "SINR",
    "mean_distance": "Mean distance",
    "angle": "Angle alignment",
    "ipnn_only": "IPNN",
    "prior_supervised": "Prior (Galkin 2020)",
    "random": "Random",
    "genie_greedy": "Genie greedy",
    "optimum_candidates": "Optimum (candidates)",
    "optimum": "Optimum",
}
#: Evaluation protocols: on the training episodes (the paper's) and on held-out seeds (greedy).
PROTOCOLS = ("online", "heldout")
#: Fields of a per-episode record in point files.
RECORD_FIELDS: tuple[str, ...] = (
    "scheme",
    "protocol",
    "train_seed",
    "episode",
    "throughput",
    "rate",
    "handovers",
    "handover_rate_per_min",
    "mean_sinr_db",
    "closest_throughput",
    "optimum_throughput",
)
#: Columns of the sweep CSV (one row per value x scheme x protocol); ``*_ci95`` are 95% Student-t
#: half-widths; ``normalised_*`` are per-episode ratios to ``reference`` on the same episode.
ROW_COLUMNS: tuple[str, ...] = (
    "sweep",
    "parameter",
    "value",
    "protocol",
    "scheme",
    "label",
    "episodes",
    "reference",
    "normalised_throughput_mean",
    "normalised_throughput_ci95",
    "normalised_throughput_median",
    "throughput_ratio_of_means",
    "throughput_mean",
    "throughput_ci95",
    "handover_rate_per_min_mean",
    "handover_rate_per_min_ci95",
    "fraction_of_optimum_mean",
    "fraction_of_optimum_ci95",
    "rate_mean",
    "mean_sinr_db_mean",
)
#: Which normalised-throughput column a plot or table shows.
NORMALISED_METRICS: dict[str, str] = {
    "ratio_of_means": "throughput_ratio_of_means",
    "mean": "normalised_throughput_mean",
    "median": "normalised_throughput_median",
}
POINT_KINDS = ("train", "baselines_online", "baselines_heldout")
_FORMAT = 1


def get_sweep(name: str) -> SweepDefinition:
    """The definition of sweep ``name`` (a key of :data:`SWEEPS`)."""
    try:
        return SWEEPS[name]
    except KeyError:
        raise ValueError(f"sweep={name!r} is unknown: allowed {sorted(SWEEPS)}") from None


# ---------------------------------------------------------------------- settings


@dataclass(frozen=True)
class SweepSettings:
    """Budgets and choices shared by every point of a sweep.

    :param base: scenario every value is applied to (the other fields stay as given here).
    :param preset: DoubleDQN hyperparameter preset ("paper": Table II; "fast").
    :param episodes: training episodes per point (None: the preset's, 2000 for "paper").
    :param last_k: online protocol: mean over the last ``last_k`` training episodes (None: 3/4 of
        ``episodes``, i.e. the paper's 1500 of 2000).
    :param eval_episodes: held-out episodes per value (0: no held-out protocol).
    :param eval_seed: first held-out reset seed (seeds ``eval_seed .. eval_seed + eval_episodes - 1``).
    :param seeds: training seeds; each seeds a model and its training env.
    :param variants: trained variants ("ipnn" = REQIBA, "none", "raw").
    :param schemes: baselines scored on the same episodes (None: every available one).
    :param overrides: DoubleDQN keyword arguments replacing the preset's (e.g. a tiny batch).
    :param prior_weights: weights file of ``prior_supervised`` (None: the shipped ones).
    :param random_seed: seed of the ``random`` baseline.
    :param save_models: keep every trained model (``models/``).
    :param tensorboard: write TensorBoard logs (training curves + HParams, ``tensorboard/``).
    """

    base: ReqibaConfig = field(default_factory=ReqibaConfig)
    preset: str = "paper"
    episodes: int | None = None
    last_k: int | None = None
    eval_episodes: int = 100
    eval_seed: int = DEFAULT_SEED
    seeds: tuple[int, ...] = (0,)
    variants: tuple[str, ...] = ("ipnn", "none", "raw")
    schemes: tuple[str, ...] | None = None
    overrides: Mapping[str, Any] = field(default_factory=dict)
    prior_weights: str | None = None
    random_seed: int = 0
    save_models: bool = True
    tensorboard: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.base, ReqibaConfig):
            raise ValueError(f"base={self.base!r} is invalid: expected a ReqibaConfig")
        if self.preset not in PRESETS:
            raise ValueError(f"preset={self.preset!r} is unknown: allowed {sorted(PRESETS)}")
        episodes = preset(self.preset)[0] if self.episodes is None else _int("episodes", self.episodes, 1)
        last_k = max(1, (3 * episodes) // 4) if self.last_k is None else _int("last_k", self.last_k, 1)
        if last_k > episodes:
            raise ValueError(f"last_k={last_k} is out of range: allowed 1..episodes={episodes}")
        object.__setattr__(self, "episodes", episodes)
        object.__setattr__(self, "last_k", last_k)
        _int("eval_episodes", self.eval_episodes, 0)
        _int("eval_seed", self.eval_seed, 0)
        _int("random_seed", self.random_seed, 0)
        seeds = tuple(_int("seeds", s, 0) for s in self.seeds)
        if not seeds or len(set(seeds)) != len(seeds):
            raise ValueError(f"seeds={list(self.seeds)!r} is invalid: expected at least one seed, all distinct")
        object.__setattr__(self, "seeds", seeds)
        variants = tuple(self.variants)
        bad = [v for v in variants if v not in LEARNED_SCHEMES]
        if bad or len(set(variants)) != len(variants):
            raise ValueError(
                f"variants={list(variants)!r} is invalid: allowed distinct values of {list(LEARNED_SCHEMES)}"
            )
        object.__setattr__(self, "variants", variants)
        schemes = tuple(available_baselines() if self.schemes is None else self.schemes)
        bad = [s for s in schemes if s not in BASELINES]
        if bad or len(set(schemes)) != len(schemes):
            raise ValueError(f"schemes={list(schemes)!r} is invalid: allowed distinct names of {list(BASELINES)}")
        object.__setattr__(self, "schemes", schemes)
        object.__setattr__(self, "overrides", _checked_overrides(self.overrides))
        if self.prior_weights is not None:
            object.__setattr__(self, "prior_weights", str(self.prior_weights))

    @property
    def eval_seeds(self) -> range:
        """The held-out reset seeds."""
        return range(self.eval_seed, self.eval_seed + self.eval_episodes)

    @property
    def online_episodes(self) -> range:
        """Indices of the training episodes the online protocol averages over (the last ``last_k``)."""
        assert self.episodes is not None and self.last_k is not None
        return range(self.episodes - self.last_k, self.episodes)


def _int(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
        raise ValueError(f"{name}={value!r} is invalid: allowed an integer >= {low}")
    return int(value)


def _checked_overrides(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """DoubleDQN keyword arguments (names checked against DoubleDQN/DQN; values must be JSON scalars)."""
    from stable_baselines3 import DQN

    from reqiba_sb3.algorithms import DoubleDQN

    allowed = (set(inspect.signature(DoubleDQN.__init__).parameters) | set(inspect.signature(DQN.__init__).parameters))
    allowed -= {"self", "policy", "env", "kwargs", "_init_setup_model", "seed", "tensorboard_log", "verbose"}
    out = dict(overrides or {})
    bad = sorted(set(out) - allowed)
    if bad:
        raise ValueError(f"overrides has unknown DoubleDQN argument(s) {bad}: allowed {sorted(allowed)}")
    for k, v in out.items():
        if not isinstance(v, bool | int | float | str | type(None)):
            raise ValueError(f"overrides[{k!r}]={v!r} is invalid: allowed a number, string, bool or None")
    return out


# ---------------------------------------------------------------------- points


@dataclass(frozen=True)
class PointSpec:
    """Everything that determines one point's result (hashed into its file name).

    :param kind: "train", "baselines_online" or "baselines_heldout".
    :param config: the scenario (``ReqibaConfig.to_dict()``).
    :param params: the kind's other inputs (seed, variant, budgets, schemes, ...), JSON values.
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
            head = f"train_{p['variant']}_seed{p['seed']}"
        elif self.kind == "baselines_online":
            head = f"baselines_online_seed{p['seed']}"
        else:
            head = "baselines_heldout"
        return f"{head}_{self.digest}"

    @property
    def name(self) -> str:
        """``<group>/<stem>``: how logs name the point."""
        return f"{self.group}/{self.stem}"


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
    parts = [f"{k}={_fmt_value(v)}" for k, v in sorted(config.items()) if default.get(k) != v]
    name = ",".join(parts) or "table1"
    if len(name) > 120:
        name = "config-" + hashlib.sha256(json.dumps(dict(config), sort_keys=True).encode()).hexdigest()[:12]
    return name


def _fmt_value(v: Any) -> str:
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        short = format(v, "g")
        return short if float(short) == v else repr(v)
    return str(v)


def sweep_values(definition: SweepDefinition, values: Sequence[float] | None, base: ReqibaConfig) -> list[float]:
    """The values of a sweep (the definition's by default), each checked by building its config.

    :raises ValueError: naming the sweep, field and value when a value is not a valid config value.
    """
    vals = list(definition.values if values is None else values)
    if not vals:
        raise ValueError(f"sweep {definition.name!r}: no values given for {definition.field}")
    out = []
    for v in vals:
        if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
            raise ValueError(f"sweep {definition.name!r}: value {v!r} for {definition.field} is not a number")
        try:
            base.replace(**{definition.field: float(v)})
        except ValueError as err:
            raise ValueError(
                f"sweep {definition.name!r}: value {v!r} is invalid for {definition.field}: {err}"
            ) from None
        out.append(float(v))
    dupes = sorted({v for v in out if out.count(v) > 1})
    if dupes:
        raise ValueError(f"sweep {definition.name!r}: repeated value(s) {dupes} for {definition.field}")
    return out


def plan_points(config: ReqibaConfig, settings: SweepSettings) -> list[PointSpec]:
    """The points of one scenario: training (variant x seed), online baselines (per seed), held-out
    baselines; longest first."""
    cfg = config.to_dict()
    held = {"eval_seed": settings.eval_seed, "eval_episodes": settings.eval_episodes}
    schemes = {
        "schemes": list(settings.schemes or ()),
        "prior_weights": settings.prior_weights,
        "random_seed": settings.random_seed,
    }
    points = [
        PointSpec(
            "train",
            cfg,
            {
                "variant": variant,
                "seed": seed,
                "preset": settings.preset,
                "episodes": settings.episodes,
                "overrides": dict(settings.overrides),
                **held,
            },
        )
        for variant in settings.variants
        for seed in settings.seeds
    ]
    if settings.schemes:
        points += [
            PointSpec("baselines_online", cfg, {"seed": seed, "episodes": settings.episodes, "last_k": settings.last_k,
                                                **schemes})
            for seed in settings.seeds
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


def _run_point_task(task: tuple[PointSpec, PointOptions]) -> PointOutput:
    """Backend entry point (one picklable argument)."""
    return run_point(*task)


def _schemes(params: Mapping[str, Any]) -> list[Any]:
    out = []
    for name in params["schemes"]:
        kwargs: dict[str, Any] = {}
        if name == "prior_supervised" and params.get("prior_weights"):
            kwargs["weights"] = params["prior_weights"]
        if name == "random":
            kwargs["seed"] = params["random_seed"]
        out.append(make_baseline(name, **kwargs))
    return resolve_schemes(out)


def _record(rec: Mapping[str, Any], protocol: str, train_seed: int | None, episode: int, scheme: str) -> dict:
    return {
        "scheme": scheme,
        "protocol": protocol,
        "train_seed": train_seed,
        "episode": int(episode),
        "throughput": float(rec["throughput"]),
        "rate": float(rec["rate"]),
        "handovers": float(rec["handovers"]),
        "handover_rate_per_min": float(rec["handover_rate_per_min"]),
        "mean_sinr_db": float(rec["mean_sinr_db"]),
        "closest_throughput": float(rec["closest_throughput"]),
        "optimum_throughput": float(rec.get("optimum_throughput", math.nan)),
    }


def _run_train(spec: PointSpec, config: ReqibaConfig, options: PointOptions) -> PointOutput:
    from reqiba_sb3.evaluation.models import ModelScheme
    from reqiba_sb3.training import save_model, train

    p = spec.params
    scheme = LEARNED_SCHEMES[p["variant"]]
    files: dict[str, bytes] = {}
    with tempfile.TemporaryDirectory(prefix="reqiba-point-") as tmp:
        tb_dir = Path(tmp) / "tb" if options.tensorboard else None
        result = train(
            config,
            episodes=p["episodes"],
            preset_name=p["preset"],
            variant=p["variant"],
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
        records = [_record(s, "online", p["seed"], k, scheme) for k, s in enumerate(result.episodes)]
        if p["eval_episodes"]:
            seeds = range(p["eval_seed"], p["eval_seed"] + p["eval_episodes"])
            ev = evaluate_schemes(config, {scheme: ModelScheme(result.model, scheme)}, seeds, torch_threads=1)
            records += [_record(r, "heldout", p["seed"], r["seed"], scheme) for r in ev.records]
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
    with torch_threads(1):
        for episode in training_episodes(config, p["seed"], indices):
            for r in _evaluate_episode(episode, schemes, Closest(), best):
                records.append(_record(r, "online", p["seed"], episode.seed, r["scheme"]))
    return PointOutput(spec, records)


def _run_baselines_heldout(spec: PointSpec, config: ReqibaConfig) -> PointOutput:
    p = spec.params
    seeds = range(p["eval_seed"], p["eval_seed"] + p["eval_episodes"])
    ev = evaluate_schemes(config, _schemes(p), seeds, optimum=True, torch_threads=1)
    return PointOutput(spec, [_record(r, "heldout", None, r["seed"], r["scheme"]) for r in ev.records])


def _collect(root: Path, prefix: str) -> dict[str, bytes]:
    files = sorted(f for f in root.rglob("*") if f.is_file())
    return {f"{prefix}/{f.relative_to(root).as_posix()}": f.read_bytes() for f in files}


#: Swept fields always listed in the HParams table (so any sweep's points can be filtered there).
_HPARAM_FIELDS = tuple(d.field for d in SWEEPS.values())
_HPARAM_KEYS = ("learning_rate", "gamma", "batch_size", "buffer_size", "train_freq", "exploration_decay")


def _write_hparams(tb_dir: Path, spec: PointSpec, records: Sequence[Mapping[str, Any]], last_k: int) -> None:
    """An HParams session (TensorBoard's HParams tab) with the point's hyperparameters and final metrics."""
    from torch.utils.tensorboard import SummaryWriter
    from torch.utils.tensorboard.summary import hparams

    p = spec.params
    algo = {**preset(p["preset"])[1], **p["overrides"]}
    hp: dict[str, Any] = {k: spec.config[k] for k in _HPARAM_FIELDS}
    hp.update(variant=p["variant"], seed=p["seed"], preset=p["preset"], episodes=p["episodes"])
    hp.update({k: algo[k] for k in _HPARAM_KEYS if isinstance(algo.get(k), int | float | str | bool)})
    metrics: dict[str, float] = {}
    online = [r for r in records if r["protocol"] == "online"][-last_k:]
    for protocol, recs in (("online", online), ("heldout", [r for r in records if r["protocol"] == "heldout"])):
        if not recs:
            continue
        stats = _stats(recs, [r["closest_throughput"] for r in recs])
        for key in ("throughput_mean", "normalised_throughput_mean", "normalised_throughput_median",
                    "throughput_ratio_of_means", "handover_rate_per_min_mean", "fraction_of_optimum_mean"):
            if math.isfinite(stats[key]):
                metrics[f"{protocol}/{key}"] = float(stats[key])
    with SummaryWriter(log_dir=str(tb_dir)) as writer:
        for summary in hparams(hp, metrics):
            writer.file_writer.add_summary(summary)
        for tag, value in metrics.items():
            writer.add_scalar(tag, value, p["episodes"])


# ---------------------------------------------------------------------- the point store


class PointStore:
    """Point files under ``<out_dir>/points``; a point is finished when its file exists.

    :param out_dir: the sweep output directory.
    """

    def __init__(self, out_dir: str | os.PathLike[str]) -> None:
        self.out_dir = Path(out_dir)

    def path(self, spec: PointSpec) -> Path:
        """The point's result file."""
        return self.out_dir / "points" / spec.group / f"{spec.stem}.json"

    def load(self, spec: PointSpec) -> PointOutput | None:
        """The finished point, or None if it has no file yet.

        :raises ValueError: if the file exists but holds another point (a hash collision or an edit).
        """
        path = self.path(spec)
        if not path.is_file():
            return None
        data = json.loads(path.read_text(encoding="utf-8"))
        if data.get("spec") != spec.identity():
            raise ValueError(f"point file {path} does not hold the point it is named after: remove it to recompute")
        return PointOutput(spec, data["records"], {}, float(data.get("seconds", math.nan)))

    def save(self, output: PointOutput) -> Path:
        """Write the point's files, then its result file (each atomically; the result file last, so a
        point counts as finished only once everything it produced is in place)."""
        for rel, blob in output.files.items():
            target = self.out_dir / rel
            atomic_write(target, lambda tmp, b=blob: Path(tmp).write_bytes(b))
        records = ",\n".join("  " + json.dumps(r) for r in output.records)
        text = (
            f'{{\n "spec": {json.dumps(output.spec.identity())},\n "seconds": {output.seconds!r},\n'
            f' "files": {json.dumps(sorted(output.files))},\n "records": [\n{records}\n ]\n}}\n'
        )
        return write_text_atomic(self.path(output.spec), text)


# ---------------------------------------------------------------------- aggregation


def _stats(recs: Sequence[Mapping[str, Any]], reference: Sequence[float]) -> dict[str, float]:
    thr = np.array([r["throughput"] for r in recs], dtype=np.float64)
    ref = np.asarray(reference, dtype=np.float64)
    opt = np.array([r["optimum_throughput"] for r in recs], dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(ref > 0, thr / ref, np.nan)
        frac = np.where(opt > 0, thr / opt, np.nan)
    finite = ratio[np.isfinite(ratio)]
    norm, norm_ci = mean_ci(ratio)
    t_mean, t_ci = mean_ci(thr)
    ho, ho_ci = mean_ci([r["handover_rate_per_min"] for r in recs])
    fr, fr_ci = mean_ci(frac)
    ref_mean = float(np.mean(ref))
    return {
        "episodes": len(recs),
        "normalised_throughput_mean": norm,
        "normalised_throughput_ci95": norm_ci,
        "normalised_throughput_median": float(np.median(finite)) if finite.size else math.nan,
        "throughput_ratio_of_means": t_mean / ref_mean if ref_mean > 0 else math.nan,
        "throughput_mean": t_mean,
        "throughput_ci95": t_ci,
        "handover_rate_per_min_mean": ho,
        "handover_rate_per_min_ci95": ho_ci,
        "fraction_of_optimum_mean": fr,
        "fraction_of_optimum_ci95": fr_ci,
        "rate_mean": float(np.mean([r["rate"] for r in recs])),
        "mean_sinr_db_mean": mean_ci([r["mean_sinr_db"] for r in recs])[0],
    }


def aggregate_value(
    records: Sequence[Mapping[str, Any]], reference: str = "closest", online_episodes: Iterable[int] | None = None
) -> list[dict[str, Any]]:
    """Per (protocol, scheme) rows of the records of one value (all its points).

    Every episode is matched across schemes by ``(protocol, training seed, episode)`` (held-out
    episodes by their reset seed only): the reference and the optimum of a learned scheme's episode
    come from the baselines scored on that same episode. The closest-BS throughput recorded by the
    training env and recomputed by the baselines must agree (they are the same episode), otherwise
    ``RuntimeError``.

    :param records: :data:`RECORD_FIELDS` dicts.
    :param reference: scheme the throughput is normalised by ("closest" or any scored baseline).
    :param online_episodes: training-episode indices the online protocol keeps (None: all).
    """
    keep = None if online_episodes is None else set(online_episodes)
    recs = [r for r in records if r["protocol"] != "online" or keep is None or r["episode"] in keep]

    def key(r: Mapping[str, Any]) -> tuple[str, int | None, int]:
        return (r["protocol"], r["train_seed"] if r["protocol"] == "online" else None, r["episode"])

    by_episode: dict[tuple[str, int | None, int], dict[str, Any]] = {}
    for r in recs:
        e = by_episode.setdefault(key(r), {"closest": r["closest_throughput"], "optimum": math.nan, "schemes": {}})
        if not math.isclose(e["closest"], r["closest_throughput"], rel_tol=1e-9, abs_tol=1e-9):
            raise RuntimeError(
                f"episode {key(r)}: closest-BS throughput {r['closest_throughput']} ({r['scheme']}) differs from "
                f"{e['closest']} recorded by another scheme: the episodes are not the same (training episodes "
                "not reproducible?)"
            )
        if math.isfinite(r["optimum_throughput"]):
            e["optimum"] = r["optimum_throughput"]
        if r["scheme"] in BASELINES:
            e["schemes"][r["scheme"]] = r["throughput"]
    rows = []
    order = [*LEARNED_SCHEMES.values(), *BASELINES]
    for protocol in PROTOCOLS:
        mine = [r for r in recs if r["protocol"] == protocol]
        names = sorted({r["scheme"] for r in mine}, key=lambda s: order.index(s) if s in order else len(order))
        for scheme in names:
            rs = [r for r in mine if r["scheme"] == scheme]
            refs = []
            for r in rs:
                e = by_episode[key(r)]
                if reference == "closest":
                    refs.append(e["closest"])
                elif reference in e["schemes"]:
                    refs.append(e["schemes"][reference])
                else:
                    raise ValueError(
                        f"reference={reference!r} was not scored on episode {key(r)}: add it to the schemes"
                    )
            filled = [{**r, "optimum_throughput": by_episode[key(r)]["optimum"]} for r in rs]
            rows.append({"protocol": protocol, "scheme": scheme, "label": SCHEME_LABELS.get(scheme, scheme),
                         "reference": reference, **_stats(filled, refs)})
    return rows


# ---------------------------------------------------------------------- running sweeps


@dataclass
class SweepResult:
    """Outputs of one sweep.

    :param definition: the sweep.
    :param values: the values run.
    :param rows: :data:`ROW_COLUMNS` dicts (value x protocol x scheme).
    :param paths: kind ("csv", "markdown", "throughput_png", "handovers_png") -> written file.
    """

    definition: SweepDefinition
    values: list[float]
    rows: list[dict[str, Any]]
    paths: dict[str, Path]

    def table(self, protocol: str = "online", metric: str = "ratio_of_means") -> str:
        """Markdown: schemes x values of the normalised throughput and the handover rate."""
        return sweep_markdown(self.definition, self.values, self.rows, protocol, metric)


@dataclass
class RunReport:
    """What :func:`run_sweeps` did.

    :param results: one :class:`SweepResult` per sweep.
    :param ran: names of the points computed by this call, with their run times (s).
    :param skipped: names of the points found finished.
    """

    results: list[SweepResult]
    ran: dict[str, float]
    skipped: list[str]


def run_sweeps(
    names: Sequence[str],
    *,
    values: Mapping[str, Sequence[float]] | None = None,
    settings: SweepSettings | None = None,
    out_dir: str | os.PathLike[str] = "results/sweeps",
    backend: str | Backend = "local",
    workers: int | None = None,
    address: str | None = None,
    reference: str = "closest",
    plot_metric: str = "ratio_of_means",
    plot_protocol: str = "online",
    plot_schemes: Sequence[str] | None = None,
    plot: bool = True,
    log: Callable[[str], None] = print,
) -> RunReport:
    """Run sweeps (their points deduplicated and run together), then write their tables and plots.

    Finished points (``<out_dir>/points/...``) are loaded, not recomputed; each new point is saved
    as soon as it finishes, so an interrupted run resumes where it stopped.

    :param names: sweep names (keys of :data:`SWEEPS`).
    :param values: sweep name -> values (default: each definition's).
    :param settings: budgets and scheme choices (default :class:`SweepSettings`: the paper's protocol).
    :param out_dir: output directory.
    :param backend: "local", "ray", or a :class:`~reqiba_sb3.experiments.backends.Backend`.
    :param workers: local processes or Ray CPUs (default: all cores); 1 runs in this process.
    :param address: Ray cluster address.
    :param reference: scheme the normalised throughput divides by ("closest" or a scored baseline).
    :param plot_metric: key of :data:`NORMALISED_METRICS` shown in plots and printed tables.
    :param plot_protocol: protocol the plots show ("online" or "heldout").
    :param plot_schemes: schemes drawn (default: :data:`reqiba_sb3.experiments.plots.DEFAULT_PLOT_SCHEMES`).
    :param plot: write the PNG plots.
    :param log: progress messages.
    :raises RuntimeError: if some point failed (the others are saved; a rerun retries the failed ones).
    """
    settings = settings or SweepSettings()
    if not names:
        raise ValueError(f"no sweep given: allowed {sorted(SWEEPS)}")
    if plot_metric not in NORMALISED_METRICS:
        raise ValueError(f"plot_metric={plot_metric!r} is unknown: allowed {list(NORMALISED_METRICS)}")
    if plot_protocol not in PROTOCOLS:
        raise ValueError(f"plot_protocol={plot_protocol!r} is unknown: allowed {list(PROTOCOLS)}")
    if reference != "closest" and reference not in (settings.schemes or ()):
        raise ValueError(
            f"reference={reference!r} is invalid: allowed 'closest' or a scheme of {list(settings.schemes or ())}"
        )
    if not settings.variants and not settings.schemes:
        raise ValueError("nothing to run: variants and schemes are both empty (give at least one of them)")
    if plot_protocol == "heldout" and settings.eval_episodes == 0:
        raise ValueError("plot_protocol='heldout' needs eval_episodes >= 1")
    unknown = sorted(set(values or {}) - set(names))
    if unknown:
        raise ValueError(f"values given for sweep(s) {unknown} that are not run: {list(names)}")
    defs = [get_sweep(n) for n in dict.fromkeys(names)]
    for d in defs:
        if getattr(settings.base, d.field) != getattr(ReqibaConfig(), d.field):
            raise ValueError(
                f"sweep {d.name!r} varies {d.field}, which the base config also sets "
                f"({d.field}={getattr(settings.base, d.field)!r}): drop it from the base config"
            )
    plan: dict[str, list[tuple[float, list[PointSpec]]]] = {}
    for d in defs:
        vals = sweep_values(d, (values or {}).get(d.name), settings.base)
        plan[d.name] = [(v, plan_points(settings.base.replace(**{d.field: v}), settings)) for v in vals]
    unique = {s.name: s for per in plan.values() for _, specs in per for s in specs}
    store = PointStore(out_dir)
    finished = {n: out for n, s in unique.items() if (out := store.load(s)) is not None}
    pending = [s for n, s in unique.items() if n not in finished]
    if finished:
        log(f"skipping {len(finished)} finished point(s):\n" + "\n".join(f"  {n}" for n in sorted(finished)))
    ran: dict[str, float] = {}
    failures: dict[str, BaseException] = {}
    if pending:
        owned = isinstance(backend, str)
        runner = make_backend(backend, workers, address) if isinstance(backend, str) else backend
        try:
            log(f"running {len(pending)} point(s) on {runner.describe()}")
            options = PointOptions(settings.tensorboard, settings.save_models, int(settings.last_k or 1))
            tasks = [(s, options) for s in pending]
            start = time.perf_counter()
            for count, (i, out) in enumerate(runner.run(_run_point_task, tasks), start=1):
                name = pending[i].name
                if isinstance(out, BaseException):
                    failures[name] = out
                    log(f"[{count}/{len(pending)}] FAILED {name}: {type(out).__name__}: {out}")
                    continue
                store.save(out)
                finished[name] = out
                ran[name] = out.seconds
                log(f"[{count}/{len(pending)}] finished {name} in {out.seconds:.1f} s "
                    f"({time.perf_counter() - start:.0f} s elapsed)")
        finally:
            if owned:
                runner.close()
    if failures:
        hint = ""
        if any(type(e).__name__ == "BrokenProcessPool" for e in failures.values()):
            hint = (
                " (a local worker process died: out of memory, killed, or, when run_sweeps is called from a "
                "script, a missing `if __name__ == '__main__':` guard, which spawned workers need)"
            )
        raise RuntimeError(
            f"{len(failures)} point(s) failed{hint} (the {len(ran)} others are saved; rerun to retry): "
            + "; ".join(f"{n}: {type(e).__name__}: {e}" for n, e in failures.items())
        )
    results = []
    for d in defs:
        rows = []
        for v, specs in plan[d.name]:
            recs = [r for s in specs for r in finished[s.name].records]
            for row in aggregate_value(recs, reference, settings.online_episodes):
                rows.append({"sweep": d.name, "parameter": d.field, "value": v, **row})
        results.append(
            write_sweep_outputs(d, [v for v, _ in plan[d.name]], rows, out_dir, plot_metric, plot_protocol,
                                plot_schemes, plot)
        )
    return RunReport(results, ran, sorted(n for n in finished if n not in ran))


def write_sweep_outputs(
    definition: SweepDefinition,
    values: Sequence[float],
    rows: Sequence[Mapping[str, Any]],
    out_dir: str | os.PathLike[str],
    metric: str = "ratio_of_means",
    protocol: str = "online",
    schemes: Sequence[str] | None = None,
    plot: bool = True,
) -> SweepResult:
    """Write ``<sweep>.csv``, ``<sweep>.md`` and (if ``plot``) ``<sweep>_throughput.png`` and
    ``<sweep>_handovers.png`` into ``out_dir``."""
    out = Path(out_dir)
    paths = {"csv": write_csv_atomic(out / f"{definition.name}.csv", rows, ROW_COLUMNS)}
    text = [f"# Sweep {definition.name}: {definition.label} ({definition.figures})\n"]
    for prot in PROTOCOLS:
        if any(r["protocol"] == prot for r in rows):
            text.append(sweep_markdown(definition, values, rows, prot, metric))
    paths["markdown"] = write_text_atomic(out / f"{definition.name}.md", "\n".join(text))
    if plot:
        from reqiba_sb3.experiments.plots import plot_sweep

        paths.update(plot_sweep(definition, rows, out, metric=metric, protocol=protocol, schemes=schemes))
    return SweepResult(definition, list(values), [dict(r) for r in rows], paths)


def sweep_markdown(
    definition: SweepDefinition,
    values: Sequence[float],
    rows: Sequence[Mapping[str, Any]],
    protocol: str = "online",
    metric: str = "ratio_of_means",
) -> str:
    """Two Markdown tables (schemes x values): normalised throughput (``metric``) and handovers/min."""
    mine = [r for r in rows if r["protocol"] == protocol]
    if not mine:
        return ""
    schemes = list(dict.fromkeys(r["scheme"] for r in mine))
    cell = {(r["scheme"], r["value"]): r for r in mine}
    header = ["scheme", *(_fmt_value(float(v)) for v in values)]
    what = {"online": "online (training episodes, last K)", "heldout": "held-out (greedy, held-out seeds)"}[protocol]
    ref = mine[0]["reference"]
    episodes = sorted({int(r["episodes"]) for r in mine})
    out = []
    for title, column, digits in (
        (f"normalised throughput vs {ref} ({metric.replace('_', ' ')})", NORMALISED_METRICS[metric], 3),
        ("handovers per minute", "handover_rate_per_min_mean", 2),
    ):
        body = [
            [SCHEME_LABELS.get(s, s), *(fmt(cell[(s, v)][column], digits) if (s, v) in cell else "-" for v in values)]
            for s in schemes
        ]
        out.append(f"**{definition.field}: {title}, {what}; episodes per cell {episodes}**\n\n"
                   + markdown_table(header, body))
    return "\n".join(out)

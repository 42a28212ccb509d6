"""Budgets and choices shared by every point of a sweep (:class:`SweepSettings`), checked on construction."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from reqiba_sb3.algorithms.hyperparams import check_hyperparams
from reqiba_sb3.baselines import BASELINES, available_baselines
from reqiba_sb3.common.checks import check_int, check_seed
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.config import CANDIDATE_RULES, CandidateRule, ReqibaConfig
from reqiba_sb3.config.variants import INTERFERENCE_MODES, learned_scheme
from reqiba_sb3.evaluation.runner import DEFAULT_SEED
from reqiba_sb3.training.presets import Preset, get_preset

#: A learned variant of a sweep: (interference mode, ``candidate_rule`` of the scenario it trains on).
LearnedVariant = tuple[str, CandidateRule]
#: The candidate rule REQIBA is also trained under by default (ours, beyond the paper: docs/model.md §11).
EXTRA_RULE = CandidateRule.PREDICTED_SINR


def default_learned(candidate_rule: CandidateRule = CandidateRule.PAPER) -> tuple[LearnedVariant, ...]:
    """The learned variants of a sweep by default: REQIBA and both ablations under the scenario's
    ``candidate_rule``, plus REQIBA under ``"predicted_sinr"`` (ours; docs/model.md §11)."""
    pairs = [(mode, candidate_rule) for mode in INTERFERENCE_MODES] + [("ipnn", EXTRA_RULE)]
    return tuple(dict.fromkeys(pairs))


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
    :param variant_seeds: training seeds of some learned variants instead of ``seeds`` (e.g. fewer for the
        ablations): variant (a mode, trained under ``base.candidate_rule``, or an ``(interference,
        candidate_rule)`` pair, as in ``interference``) -> its seeds. Stored with pair keys. The online
        baselines of a candidate rule are scored on the training episodes of every seed of its variants.
    :param interference: the learned variants: each an interference mode of
        :data:`~reqiba_sb3.config.variants.INTERFERENCE_MODES` ("ipnn" = REQIBA, "none", "raw"), trained under
        ``base.candidate_rule``, or an ``(interference, candidate_rule)`` pair, trained on
        ``base.replace(candidate_rule=...)``. None: :func:`default_learned`. Stored as pairs.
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
    # As given (a rule by its name or as a CandidateRule); __post_init__ turns them into LearnedVariants.
    interference: tuple[str | tuple[str, str], ...] | None = None
    variant_seeds: Mapping[str | tuple[str, str], tuple[int, ...]] = field(default_factory=dict)
    schemes: tuple[str, ...] | None = None
    overrides: Mapping[str, Any] = field(default_factory=dict)
    prior_weights: str | None = None
    random_seed: int = 0
    save_models: bool = True
    tensorboard: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.base, ReqibaConfig):
            raise ReqibaValueError(f"base={self.base!r} is invalid: expected a ReqibaConfig")
        found = get_preset(self.preset)
        episodes = found.episodes if self.episodes is None else check_int("episodes", self.episodes, 1)
        last_k = max(1, (3 * episodes) // 4) if self.last_k is None else check_int("last_k", self.last_k, 1)
        if last_k > episodes:
            raise ReqibaValueError(f"last_k={last_k} is out of range: allowed 1..episodes={episodes}")
        object.__setattr__(self, "episodes", episodes)
        object.__setattr__(self, "last_k", last_k)
        check_int("eval_episodes", self.eval_episodes, 0)
        check_seed("eval_seed", self.eval_seed)
        check_seed("random_seed", self.random_seed)
        object.__setattr__(self, "seeds", _checked_seeds("seeds", self.seeds))
        object.__setattr__(self, "interference", _checked_learned(self.interference, self.base.candidate_rule))
        object.__setattr__(self, "variant_seeds", self._checked_variant_seeds())
        schemes = tuple(available_baselines() if self.schemes is None else self.schemes)
        bad = [s for s in schemes if s not in BASELINES]
        if bad or len(set(schemes)) != len(schemes):
            raise ReqibaValueError(f"schemes={list(schemes)!r} is invalid: allowed distinct names of {list(BASELINES)}")
        object.__setattr__(self, "schemes", schemes)
        object.__setattr__(self, "overrides", _checked_overrides(found, self.overrides))
        if self.prior_weights is not None:
            object.__setattr__(self, "prior_weights", str(self.prior_weights))

    @property
    def learned(self) -> tuple[LearnedVariant, ...]:
        """The learned variants as ``(interference, candidate_rule)`` pairs."""
        # the field is typed as given (bare modes too); __post_init__ replaced it with checked pairs
        return tuple(self.interference or ())  # type: ignore[arg-type]

    def seeds_of(self, variant: LearnedVariant) -> tuple[int, ...]:
        """The training seeds of a learned variant (its ``variant_seeds`` entry, else ``seeds``)."""
        return self.variant_seeds.get(variant, self.seeds)

    def online_seeds(self, candidate_rule: CandidateRule) -> tuple[int, ...]:
        """The seeds whose training episodes the online baselines of ``candidate_rule`` are scored on: every
        seed of its learned variants (in order of first use), ``seeds`` if it has none."""
        seeds = [s for v in self.learned if v[1] == candidate_rule for s in self.seeds_of(v)]
        return tuple(dict.fromkeys(seeds)) or self.seeds

    def _checked_variant_seeds(self) -> dict[LearnedVariant, tuple[int, ...]]:
        given = self.variant_seeds
        if not isinstance(given, Mapping):
            raise ReqibaValueError(f"variant_seeds={given!r} is invalid: expected a mapping variant -> seeds")
        out: dict[LearnedVariant, tuple[int, ...]] = {}
        for key, seeds in given.items():
            variant = _checked_learned((key,), self.base.candidate_rule)[0]
            if variant not in self.learned:
                raise ReqibaValueError(
                    f"variant_seeds names {key!r}, which is not a learned variant of this sweep: {list(self.learned)}"
                )
            if variant in out:
                raise ReqibaValueError(f"variant_seeds names {variant} twice")
            out[variant] = _checked_seeds(f"variant_seeds[{key!r}]", seeds)
        return out

    @property
    def eval_seeds(self) -> range:
        """The held-out reset seeds."""
        return range(self.eval_seed, self.eval_seed + self.eval_episodes)

    def budget_text(self) -> str:
        """One line for tables and plot titles, e.g. ``preset fast, 500 training episodes per point (online: the
        last 375), held-out: 100 episodes, 1 seed``, or with :attr:`variant_seeds` ``..., 5 seeds
        (ddqn_none, ddqn_raw: 3)``."""
        held = f"held-out: {self.eval_episodes} episodes" if self.eval_episodes else "no held-out episodes"
        text = (
            f"preset {self.preset}, {self.episodes} training episodes per point (online: the last {self.last_k}), "
            f"{held}, {_count(len(self.seeds), 'seed')}"
        )
        others: dict[int, list[str]] = {}
        for variant, seeds in self.variant_seeds.items():
            if seeds != self.seeds:
                others.setdefault(len(seeds), []).append(learned_scheme(*variant))
        if others:
            text += " (" + "; ".join(f"{', '.join(v)}: {n}" for n, v in others.items()) + ")"
        return text

    @property
    def online_episodes(self) -> range:
        """Indices of the training episodes the online protocol averages over (the last ``last_k``)."""
        assert self.episodes is not None and self.last_k is not None
        return range(self.episodes - self.last_k, self.episodes)


def _count(n: int, word: str) -> str:
    return f"{n} {word}{'s' if n != 1 else ''}"


def _checked_seeds(name: str, seeds: Any) -> tuple[int, ...]:
    """Distinct training seeds (ints >= 0), at least one."""
    if isinstance(seeds, str | bytes) or not isinstance(seeds, tuple | list | range):
        raise ReqibaValueError(f"{name}={seeds!r} is invalid: expected a list of seeds")
    out = tuple(check_int(name, s, 0) for s in seeds)
    if not out or len(set(out)) != len(out):
        raise ReqibaValueError(f"{name}={list(seeds)!r} is invalid: expected at least one seed, all distinct")
    return out


def _checked_learned(
    interference: tuple[str | tuple[str, str], ...] | None, candidate_rule: CandidateRule
) -> tuple[LearnedVariant, ...]:
    """The learned variants as distinct ``(interference, candidate_rule)`` pairs (a bare mode takes the
    scenario's rule), each checked."""
    if interference is None:
        return default_learned(candidate_rule)
    if isinstance(interference, str):
        raise ReqibaValueError(
            f"interference={interference!r} is invalid: expected a list of modes or (mode, rule) pairs"
        )
    pairs = []
    mode: object
    rule: object
    for item in interference:
        if isinstance(item, str):
            mode, rule = item, candidate_rule
        elif isinstance(item, tuple | list) and len(item) == 2:
            mode, rule = item
        else:
            mode, rule = None, None
        if mode not in INTERFERENCE_MODES or rule not in CANDIDATE_RULES:
            raise ReqibaValueError(
                f"interference={list(interference)!r} is invalid: {item!r} is not a mode of {list(INTERFERENCE_MODES)} "
                f"or an (interference, candidate_rule) pair with a rule of {list(CANDIDATE_RULES)}"
            )
        pairs.append((str(mode), CandidateRule(rule)))
    if len(set(pairs)) != len(pairs):
        raise ReqibaValueError(f"interference={list(interference)!r} is invalid: repeated variant(s)")
    return tuple(pairs)


def _checked_overrides(found: Preset, overrides: Mapping[str, Any]) -> dict[str, Any]:
    """DoubleDQN keyword arguments, checked as ``reqiba train`` checks them (names and values, with the
    preset's), before any point runs; the values must also be JSON scalars (they are hashed into points)."""

    out = dict(overrides or {})
    for k, v in out.items():
        if not isinstance(v, bool | int | float | str | type(None)):
            raise ReqibaValueError(f"overrides[{k!r}]={v!r} is invalid: allowed a number, string, bool or None")
    check_hyperparams(found.hyperparams_with(out))
    return out

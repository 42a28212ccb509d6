"""Result-table schemes: the one factory that builds baselines from their names and options
(:func:`make_schemes`), and the one table of scheme ids and display labels (:func:`scheme_label`).

``reqiba evaluate``, the sweeps and the demo build every baseline here, so the options that some
baselines take (the prior classifier's weights file, the random scheme's seed) are handled in one
place. A scheme id in a result table is:

- a baseline's registry name (:data:`reqiba_sb3.baselines.BASELINES`), e.g. ``closest``;
- a trained variant's :func:`~reqiba_sb3.config.variants.learned_scheme`, e.g. ``ddqn_ipnn`` or
  ``ddqn_ipnn_predicted_sinr`` (label :func:`~reqiba_sb3.config.variants.learned_label`);
- a candidate-set bound (:data:`CANDIDATE_BOUNDS`) computed for a candidate rule other than the
  paper's: :func:`baseline_scheme`, e.g. ``optimum_candidates_predicted_sinr``, labelled
  "Optimum (predicted-SINR candidates)".
"""

from __future__ import annotations

import os
from collections.abc import Iterable

from reqiba_sb3.baselines import BASELINES, AssociationScheme, make_baseline
from reqiba_sb3.config import CandidateRule
from reqiba_sb3.config.variants import (
    INTERFERENCE_MODES,
    learned_label,
    learned_scheme,
    parse_learned_scheme,
)

#: Display name of each baseline (the paper's where it has one; ``ipnn_sinr`` and ``lookahead_planner`` are ours).
BASELINE_LABELS: dict[str, str] = {
    "closest": "Closest BS",
    "omni_sinr": "SINR",
    "mean_distance": "Mean distance",
    "angle": "Angle alignment",
    "ipnn_only": "IPNN",
    "ipnn_sinr": "IPNN predicted SINR (all BSs)",
    "lookahead_planner": "Look-ahead planner (all BSs)",
    "prior_supervised": "Prior (Galkin 2020)",
    "random": "Random",
    "genie_greedy": "Genie greedy",
    "optimum_candidates": "Optimum (candidates)",
    "optimum": "Optimum",
}
#: Reference bounds defined over the env's candidate sets: their value depends on the candidate rule,
#: so a table that holds several rules names each (:func:`baseline_scheme`).
CANDIDATE_BOUNDS: tuple[str, ...] = ("genie_greedy", "optimum_candidates")


def make_scheme(
    name: str, *, prior_weights: str | os.PathLike[str] | None = None, random_seed: int = 0
) -> AssociationScheme:
    """The baseline registered as ``name``, with the options that apply to it.

    :param name: a key of :data:`reqiba_sb3.baselines.BASELINES`.
    :param prior_weights: weights file of ``prior_supervised`` (None: the shipped weights).
    :param random_seed: seed of ``random`` (its slot at step t of the episode of seed s is drawn from
        ``default_rng([random_seed, s])``).
    """
    if name == "prior_supervised" and prior_weights is not None:
        return make_baseline(name, weights=prior_weights)
    if name == "random":
        return make_baseline(name, seed=random_seed)
    return make_baseline(name)


def make_schemes(
    names: Iterable[str], *, prior_weights: str | os.PathLike[str] | None = None, random_seed: int = 0
) -> list[AssociationScheme]:
    """:func:`make_scheme` of each name, in order (options as there)."""
    return [make_scheme(n, prior_weights=prior_weights, random_seed=random_seed) for n in names]


def baseline_scheme(name: str, candidate_rule: CandidateRule | str = CandidateRule.PAPER) -> str:
    """Scheme id of baseline ``name`` scored on episodes of a scenario with ``candidate_rule``.

    The bounds of :data:`CANDIDATE_BOUNDS` get the rule as a suffix unless it is the paper's
    (``optimum_candidates_predicted_sinr``); every other baseline keeps its name.
    """
    rule = CandidateRule.parse(candidate_rule)
    return f"{name}{rule.scheme_suffix}" if name in CANDIDATE_BOUNDS else name


def scheme_label(scheme: str) -> str:
    """Display label of a scheme id (the id itself when it is none of the kinds above)."""
    learned = parse_learned_scheme(scheme)
    if learned is not None:
        return learned_label(*learned)
    for name in CANDIDATE_BOUNDS:
        for rule in CandidateRule:
            if rule is not CandidateRule.PAPER and scheme == baseline_scheme(name, rule):
                return f"{BASELINE_LABELS[name].removesuffix(' (candidates)')} ({rule.label})"
    return BASELINE_LABELS.get(scheme, scheme)


def scheme_ids() -> list[str]:
    """Every scheme id a result table can hold, in table order: the learned variants (paper rule first),
    then the baselines, each bound followed by its other-rule ids."""
    learned = [learned_scheme(mode, rule) for rule in CandidateRule for mode in INTERFERENCE_MODES]
    baselines = [
        baseline_scheme(name, rule)
        for name in BASELINES
        for rule in (CandidateRule if name in CANDIDATE_BOUNDS else (CandidateRule.PAPER,))
    ]
    return [*learned, *baselines]

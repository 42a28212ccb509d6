"""The learned variants and their one name (no torch here).

A learned variant is named by the interference input of its features extractor, everywhere: the
extractor's ``interference`` keyword, ``train(interference=...)``, ``reqiba train --interference``,
the sweeps' settings and point files. Result tables name a trained scheme by
:func:`learned_scheme` of that mode and the scenario's candidate rule, and label it with
:func:`learned_label`.

========= ==================================================== ==========================
mode      Q-network input                                      paper's name (Section VI)
========= ==================================================== ==========================
ipnn      i_zeta from the frozen IPNN (REQIBA)                 "IPNN+DDQN"
none      no interference input                                "DDQN (No Int.)"
raw       the interferer matrices F, L and the mask, no IPNN   "DDQN (With Int.)"
========= ==================================================== ==========================
"""

from __future__ import annotations

from reqiba_sb3.common.errors import ReqibaValueError, shorten
from reqiba_sb3.config.candidate_rule import CandidateRule

#: Interference inputs of the features extractor: the one name of each learned variant.
INTERFERENCE_MODES: tuple[str, ...] = ("ipnn", "none", "raw")
#: Display name of each mode (the paper's names; REQIBA is the "ipnn" mode).
INTERFERENCE_LABELS: dict[str, str] = {
    "ipnn": "REQIBA (IPNN+DDQN)",
    "none": "DDQN (No Int.)",
    "raw": "DDQN (With Int.)",
}


def check_interference(interference: str) -> str:
    """``interference`` if it is one of :data:`INTERFERENCE_MODES`, else ``ValueError`` naming it."""
    if not isinstance(interference, str) or interference not in INTERFERENCE_MODES:
        raise ReqibaValueError(f"interference={shorten(interference)} is invalid: allowed {list(INTERFERENCE_MODES)}")
    return interference


def learned_scheme(interference: str, candidate_rule: CandidateRule | str = CandidateRule.PAPER) -> str:
    """Scheme id of a trained variant in result tables, e.g. ``ddqn_ipnn``, ``ddqn_ipnn_predicted_sinr``,
    ``ddqn_ipnn_lookahead`` (the look-ahead agent, docs/lookahead.md).

    :param interference: the extractor's interference mode.
    :param candidate_rule: the training scenario's ``candidate_rule`` (a rule or its name).
    """
    check_interference(interference)
    return f"ddqn_{interference}{CandidateRule.parse(candidate_rule).scheme_suffix}"


def learned_label(interference: str, candidate_rule: CandidateRule | str = CandidateRule.PAPER) -> str:
    """Display name of a trained variant, e.g. ``REQIBA (IPNN+DDQN)``, ``REQIBA (predicted-SINR candidates)``,
    ``REQIBA (look-ahead)``."""
    check_interference(interference)
    rule = CandidateRule.parse(candidate_rule)
    if rule is CandidateRule.PAPER:
        return INTERFERENCE_LABELS[interference]
    if interference == "ipnn":
        return f"REQIBA ({rule.learned_label})"
    return f"{INTERFERENCE_LABELS[interference][:-1]}, {rule.learned_label})"


def parse_learned_scheme(scheme: str) -> tuple[str, CandidateRule] | None:
    """``(interference, candidate_rule)`` of a scheme id made by :func:`learned_scheme`, or None."""
    for rule in CandidateRule:
        for mode in INTERFERENCE_MODES:
            if scheme == learned_scheme(mode, rule):
                return mode, rule
    return None

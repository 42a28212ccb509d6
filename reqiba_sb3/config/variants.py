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

from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.config import CANDIDATE_RULES

#: Interference inputs of the features extractor: the one name of each learned variant.
INTERFERENCE_MODES: tuple[str, ...] = ("ipnn", "none", "raw")
#: Display name of each mode (the paper's names; REQIBA is the "ipnn" mode).
INTERFERENCE_LABELS: dict[str, str] = {
    "ipnn": "REQIBA (IPNN+DDQN)",
    "none": "DDQN (No Int.)",
    "raw": "DDQN (With Int.)",
}
#: What the candidates of each ``ReqibaConfig.candidate_rule`` are, in labels.
CANDIDATE_RULE_LABELS: dict[str, str] = {
    "paper": "paper candidates",
    "predicted_sinr": "predicted-SINR candidates",
    "lookahead": "look-ahead candidates",
}
#: Learned variants named otherwise than by their candidates: under the look-ahead rule the agent also
#: reads the look-ahead rates (docs/lookahead.md), e.g. "REQIBA (look-ahead)".
LEARNED_RULE_LABELS: dict[str, str] = {"lookahead": "look-ahead"}


def check_interference(interference: str) -> str:
    """``interference`` if it is one of :data:`INTERFERENCE_MODES`, else ``ValueError`` naming it."""
    if interference not in INTERFERENCE_MODES:
        raise ReqibaValueError(f"interference={interference!r} is invalid: allowed {list(INTERFERENCE_MODES)}")
    return interference


def learned_scheme(interference: str, candidate_rule: str = "paper") -> str:
    """Scheme id of a trained variant in result tables, e.g. ``ddqn_ipnn``, ``ddqn_ipnn_predicted_sinr``,
    ``ddqn_ipnn_lookahead`` (the look-ahead agent, docs/lookahead.md).

    :param interference: the extractor's interference mode.
    :param candidate_rule: the training scenario's ``candidate_rule``.
    """
    check_interference(interference)
    if candidate_rule not in CANDIDATE_RULES:
        raise ReqibaValueError(f"candidate_rule={candidate_rule!r} is invalid: allowed {list(CANDIDATE_RULES)}")
    return f"ddqn_{interference}" if candidate_rule == "paper" else f"ddqn_{interference}_{candidate_rule}"


def learned_label(interference: str, candidate_rule: str = "paper") -> str:
    """Display name of a trained variant, e.g. ``REQIBA (IPNN+DDQN)``, ``REQIBA (predicted-SINR candidates)``,
    ``REQIBA (look-ahead)``."""
    learned_scheme(interference, candidate_rule)  # validates both
    if candidate_rule == "paper":
        return INTERFERENCE_LABELS[interference]
    suffix = LEARNED_RULE_LABELS.get(candidate_rule, CANDIDATE_RULE_LABELS[candidate_rule])
    if interference == "ipnn":
        return f"REQIBA ({suffix})"
    return f"{INTERFERENCE_LABELS[interference][:-1]}, {suffix})"


def parse_learned_scheme(scheme: str) -> tuple[str, str] | None:
    """``(interference, candidate_rule)`` of a scheme id made by :func:`learned_scheme`, or None."""
    for rule in CANDIDATE_RULES:
        for mode in INTERFERENCE_MODES:
            if scheme == learned_scheme(mode, rule):
                return mode, rule
    return None

"""How the zeta candidate slots are chosen at each step: one :class:`CandidateRule` value, asked what it implies.

The rules: the paper's (Section IV.A: zeta/2 closest + zeta/2 strongest), the predicted-SINR rule (ours;
docs/model.md §9, §11) and the look-ahead rule (ours; docs/lookahead.md). Code that depends on the rule asks
one of the properties below instead of comparing strings; the env's choice of the slots is
:mod:`reqiba_sb3.envs.candidates`.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Any

from reqiba_sb3.common.errors import ReqibaValueError


class CandidateRule(StrEnum):
    """The candidate rule of a scenario (``ReqibaConfig.candidate_rule``).

    A ``str`` subclass: ``CandidateRule.PAPER == "paper"``, and ``json.dumps`` writes its value. Its ``repr``
    is the value's (``'paper'``), so that messages and the config's ``repr`` read as with a plain string.
    """

    #: zeta/2 closest + zeta/2 strongest BSs, duplicates kept (the paper's Section IV.A).
    PAPER = "paper"
    #: the zeta BSs of the highest IPNN-predicted directional SINR, no duplicates (ours; docs/model.md §11).
    PREDICTED_SINR = "predicted_sinr"
    #: the zeta BSs of the highest value of a ``lookahead_steps``-step plan that switches to them now, no
    #: duplicates (ours; docs/lookahead.md).
    LOOKAHEAD = "lookahead"

    def __repr__(self) -> str:
        return repr(self.value)

    @classmethod
    def parse(cls, value: Any, name: str = "candidate_rule") -> CandidateRule:
        """``value`` (a rule or its name) as a :class:`CandidateRule`.

        :param value: the value given.
        :param name: the field or argument, for the message.
        :raises ReqibaValueError: ``<name>=<value> is invalid: allowed values are [...]``.
        """
        try:
            return cls(value)
        except (ValueError, TypeError):
            raise ReqibaValueError(f"{name}={value!r} is invalid: allowed values are {list(CANDIDATE_RULES)}") from None

    @property
    def predicts(self) -> bool:
        """Whether the slots are ranked by IPNN predictions (the env needs the IPNN to choose them)."""
        return self is not CandidateRule.PAPER

    @property
    def distinct(self) -> bool:
        """Whether the zeta slots hold distinct BSs (so at least zeta BSs are needed) and the serving BS keeps
        the last slot when it is not among them; the paper's rule keeps duplicates and needs zeta/2 BSs."""
        return self is not CandidateRule.PAPER

    @property
    def plans_ahead(self) -> bool:
        """Whether the slots are ranked by a look-ahead plan (needs ``lookahead_steps >= 1``)."""
        return self is CandidateRule.LOOKAHEAD

    @property
    def label(self) -> str:
        """What the candidates are, in labels: ``"paper candidates"``, ``"predicted-SINR candidates"``, ..."""
        return _LABELS[self]

    @property
    def learned_label(self) -> str:
        """How a variant trained under this rule is named in labels: as :attr:`label`, except that the
        look-ahead agent also reads the look-ahead rates (docs/lookahead.md), e.g. "REQIBA (look-ahead)"."""
        return "look-ahead" if self is CandidateRule.LOOKAHEAD else self.label

    @property
    def scheme_suffix(self) -> str:
        """The suffix of the scheme ids of results under this rule: ``""`` for the paper's, else ``"_<rule>"``."""
        return "" if self is CandidateRule.PAPER else f"_{self.value}"


_LABELS = {
    CandidateRule.PAPER: "paper candidates",
    CandidateRule.PREDICTED_SINR: "predicted-SINR candidates",
    CandidateRule.LOOKAHEAD: "look-ahead candidates",
}
#: The rules' names (plain strings), in declaration order.
CANDIDATE_RULES: tuple[str, ...] = tuple(rule.value for rule in CandidateRule)

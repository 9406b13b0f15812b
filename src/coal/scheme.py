"""The control schemes compared in Sec. V: CEN, DEC, COO(a|b), CIR(a|b).

A scheme is one frozen record, parsed once at the boundary (CLI, workflow,
notebooks) from any of its spellings: the run id ``'coo_b'``, the label
``'COO(b)'``, or a rule and a cost index. Nothing else in the package maps
strings to schemes.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal, cast, get_args

from coal.config import ConfigError

__all__ = ["COST_INDICES", "RULES", "SCHEMES", "CostIndex", "Rule", "Scheme", "SchemeError"]

#: How the players are organised: centralized, decentralized, or bargaining by
#: COO (eq. (12)) or CIR (eq. (13)-(14)).
Rule = Literal["cen", "dec", "coo", "cir"]
#: Cooperation-cost index (Sec. V): (a) ``(|P1| + |P2|)^2``, (b) enabled links.
CostIndex = Literal["a", "b"]

RULES: tuple[Rule, ...] = get_args(Rule)
COST_INDICES: tuple[CostIndex, ...] = get_args(CostIndex)
_COALITIONAL: tuple[Rule, ...] = ("coo", "cir")


class SchemeError(ConfigError):
    """A scheme that does not exist; the message names the value and what is allowed."""


@dataclass(frozen=True, order=True)
class Scheme:
    """One control scheme of Table I.

    Attributes
    ----------
    rule
        ``'cen'``, ``'dec'``, ``'coo'`` or ``'cir'``.
    cost
        Cooperation-cost index ``'a'`` or ``'b'`` for COO and CIR, ``None`` otherwise.

    """

    rule: Rule
    cost: CostIndex | None = None

    def __post_init__(self) -> None:
        if self.rule not in RULES:
            raise SchemeError(f"scheme {self.rule!r} is not allowed: must be one of {_allowed()}")
        if self.rule in _COALITIONAL and self.cost not in COST_INDICES:
            raise SchemeError(
                f"cost {self.cost!r} is not allowed for scheme {self.rule!r}: must be one of "
                f"{', '.join(COST_INDICES)}"
            )
        if self.rule not in _COALITIONAL and self.cost is not None:
            raise SchemeError(
                f"cost {self.cost!r} is not allowed for scheme {self.rule!r}: "
                "it takes no cost index"
            )

    @property
    def coalitional(self) -> bool:
        """Whether players bargain (COO, CIR) rather than keep a fixed structure."""
        return self.rule in _COALITIONAL

    @property
    def label(self) -> str:
        """Table label, e.g. ``'COO(b)'`` or ``'CEN'``."""
        return self.rule.upper() + (f"({self.cost})" if self.cost else "")

    @property
    def run_id(self) -> str:
        """File-name id, e.g. ``'coo_b'`` or ``'cen'``."""
        return self.rule + (f"_{self.cost}" if self.cost else "")

    def __str__(self) -> str:
        return self.label

    @classmethod
    def parse(cls, text: str | Scheme) -> Scheme:
        """Read a scheme from its run id (``'coo_b'``) or its label (``'COO(b)'``).

        Raises
        ------
        SchemeError
            If ``text`` names no scheme.

        """
        if isinstance(text, Scheme):
            return text
        if not isinstance(text, str):
            raise SchemeError(f"scheme {text!r} is not allowed: must be one of {_allowed()}")
        m = re.fullmatch(r"([a-z]+)(?:_([a-z])|\(([a-z])\))?", text.strip().lower())
        if m is None:
            raise SchemeError(f"scheme {text!r} is not allowed: must be one of {_allowed()}")
        rule, cost = m.group(1), m.group(2) or m.group(3)
        if rule not in RULES:
            raise SchemeError(f"scheme {text!r} is not allowed: must be one of {_allowed()}")
        return cls(cast(Rule, rule), cast(CostIndex | None, cost))

    @classmethod
    def of(cls, rule: str, cost: str | None = None) -> Scheme:
        """Build a scheme from a rule and a cost index, as the CLI's two options give them."""
        if rule not in RULES:
            raise SchemeError(f"scheme {rule!r} is not allowed: must be one of {_allowed()}")
        return cls(rule, cast(CostIndex | None, cost))


#: Table I's six runs, in the paper's order.
SCHEMES: tuple[Scheme, ...] = (
    Scheme("cen"),
    Scheme("dec"),
    Scheme("coo", "a"),
    Scheme("coo", "b"),
    Scheme("cir", "a"),
    Scheme("cir", "b"),
)


def _allowed() -> str:
    return ", ".join(s.run_id for s in SCHEMES)

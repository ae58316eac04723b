"""Conditions, productions and production sets (paper §II).

A production is ``condition(s) / action``: one or more conditions over {0,1,*}
(a conjunction: every condition must match a message on the list) and exactly
one action over {0,1}. A condition may be *negated* (written ``~pattern``):
it is satisfied when *no* message on the list matches the pattern (Holland's
negated condition). Each production carries a label, a priority (default 0)
and a strength (default 1.0).

Examples:
    >>> p = Production.of(["0011*"], "10100", label="align_on_rats")
    >>> p.satisfied_by(["00111"])
    True
    >>> p.satisfied_by(["00010"])
    False
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field

from mrcps.bits import from_bits, mask_value
from mrcps.errors import ConfigError, MessageError, WidthError
from mrcps.limits import check_limit

__all__ = ["Condition", "Production", "ProductionSet"]


@dataclass(frozen=True)
class Condition:
    """One condition of a production: a pattern over {0,1,*}, possibly negated.

    Attributes:
        pattern: the ternary string; ``*`` matches 0 and 1.
        negated: when true the condition holds iff no message matches ``pattern``.
    """

    pattern: str
    negated: bool = False
    mask: int = field(init=False, repr=False, compare=False)
    value: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        mask, value = mask_value(self.pattern)
        object.__setattr__(self, "mask", mask)
        object.__setattr__(self, "value", value)

    @classmethod
    def parse(cls, text: str) -> Condition:
        """Build a condition from ``"01*"`` or ``"~01*"`` (``_`` separators allowed)."""
        negated = text.startswith("~")
        return cls(text[1:].replace("_", "") if negated else text.replace("_", ""), negated)

    @property
    def width(self) -> int:
        """Number of characters of the pattern."""
        return len(self.pattern)

    @property
    def specificity(self) -> float:
        """Fraction of positions that are not ``*``."""
        return (len(self.pattern) - self.pattern.count("*")) / len(self.pattern)

    def matches(self, message: str | int) -> bool:
        """Whether one message matches the pattern (negation not applied)."""
        value = from_bits(message) if isinstance(message, str) else message
        return value & self.mask == self.value

    def satisfied_by(self, messages: Iterable[str | int]) -> bool:
        """Whether the condition holds on a message list (negation applied)."""
        hit = any(self.matches(m) for m in messages)
        return not hit if self.negated else hit

    def __str__(self) -> str:
        return ("~" if self.negated else "") + self.pattern


@dataclass(frozen=True)
class Production:
    """A production ``conditions / action``.

    Attributes:
        conditions: one or more conditions, all of which must hold.
        action: the message posted when the production is satisfied.
        label: a name, unique within its production set.
        priority: larger wins list space first under the ``priority`` policy.
        strength: non-negative; weights the ``strength`` policy and learning.
        source: where it came from (``expert`` for expert advice, ``""`` otherwise).
        protected: the genetic algorithm never deletes it.
    """

    conditions: tuple[Condition, ...]
    action: str
    label: str = ""
    priority: int = 0
    strength: float = 1.0
    source: str = ""
    protected: bool = False

    def __post_init__(self) -> None:
        if not self.conditions:
            raise ConfigError(f"production {self.label!r} needs at least one condition")
        if not self.action or set(self.action) - {"0", "1"}:
            raise MessageError(f"production {self.label!r}: action {self.action!r} is not a bit string over {{0,1}}")
        for cond in self.conditions:
            if cond.width != len(self.action):
                raise WidthError(
                    f"production {self.label!r}: condition {cond} has {cond.width} bits, action has {len(self.action)}"
                )
        if not (math.isfinite(self.strength) and self.strength >= 0):
            raise ConfigError(f"production {self.label!r}: strength must be a finite number >= 0, got {self.strength}")

    @classmethod
    def of(
        cls,
        conditions: Sequence[str],
        action: str,
        *,
        label: str = "",
        priority: int = 0,
        strength: float = 1.0,
    ) -> Production:
        """Build a production from condition texts such as ``["0011*", "~10000"]``."""
        return cls(tuple(Condition.parse(c) for c in conditions), action.replace("_", ""), label, priority, strength)

    @property
    def width(self) -> int:
        """The message width n."""
        return len(self.action)

    @property
    def action_value(self) -> int:
        """The action as an integer."""
        return int(self.action, 2)

    def satisfied_by(self, messages: Iterable[str | int]) -> bool:
        """Whether every condition holds on the message list (reference semantics)."""
        listed = list(messages)
        return all(c.satisfied_by(listed) for c in self.conditions)

    def __str__(self) -> str:
        return ", ".join(map(str, self.conditions)) + " / " + self.action


@dataclass(frozen=True)
class ProductionSet:
    """An ordered set of productions of one width, with optional header settings.

    Attributes:
        productions: in file order; the order breaks ties under ``priority``.
        width: the message width n.
        capacity: the list capacity m declared by the file, or ``None``.
        policy: the selection policy declared by the file, or ``None``.
        externals: declared patterns of the messages the outside world may post.
    """

    productions: tuple[Production, ...]
    width: int
    capacity: int | None = None
    policy: str | None = None
    externals: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.width < 1:
            raise WidthError(f"width must be >= 1, got {self.width}")
        check_limit("width", self.width)
        check_limit("productions", len(self.productions))
        seen: set[str] = set()
        for p in self.productions:
            if p.width != self.width:
                raise WidthError(f"production {p.label!r} has width {p.width}, the set has width {self.width}")
            if p.label in seen:
                raise ConfigError(f"duplicate label {p.label!r}")
            seen.add(p.label)
        for e in self.externals:
            if len(e) != self.width:
                raise WidthError(f"external pattern {e!r} has {len(e)} bits, expected {self.width}")
        if self.capacity is not None and self.capacity < 1:
            raise ConfigError(f"capacity must be >= 1, got {self.capacity}")

    @classmethod
    def of(cls, productions: Iterable[Production], width: int | None = None, **header: object) -> ProductionSet:
        """Build a set, labelling unlabelled productions ``p1``, ``p2``, … by position."""
        prods = list(productions)
        if width is None:
            if not prods:
                raise WidthError("an empty production set needs an explicit width")
            width = prods[0].width
        labelled = tuple(p if p.label else dataclasses.replace(p, label=f"p{i}") for i, p in enumerate(prods, 1))
        return cls(labelled, width, **header)  # type: ignore[arg-type]

    def __len__(self) -> int:
        return len(self.productions)

    def __iter__(self) -> Iterator[Production]:
        return iter(self.productions)

    def __getitem__(self, index: int) -> Production:
        return self.productions[index]

    def by_label(self, label: str) -> Production:
        """Return the production with this label.

        Raises:
            KeyError: when no production has it.
        """
        for p in self.productions:
            if p.label == label:
                return p
        raise KeyError(label)

"""Static checks of a production set (``mrcps check``).

* duplicate productions (same conditions, as a set, and same action);
* productions that can never fire: some positive condition matches none of the
  messages that can ever be on the list, the set's actions plus the declared
  external patterns;
* (for robot programs) pairs of productions that can post contradictory robot control
  commands in the same step (:func:`contradictory_productions`);
* whether every non-empty list satisfies some production, so that the list can
  never empty by itself (paper §II, covers). A production with only positive
  conditions is satisfied by a one-message list exactly when the message matches
  the intersection of its conditions; productions with negated conditions are
  left out of the cover, since more messages can switch them off.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from itertools import combinations
from typing import Any

from mrcps.analysis.cover import CoverResult, covers
from mrcps.bits import mask_value
from mrcps.production import Condition, Production, ProductionSet

__all__ = ["CheckReport", "Contradiction", "check_productions", "contradictory_productions", "intersect"]


@dataclass(frozen=True)
class CheckReport:
    """What :func:`check_productions` found.

    Attributes:
        duplicates: groups of labels of identical productions.
        never_fire: labels of productions that can never be satisfied, with the condition to blame.
        cover: whether the single-message patterns cover {0,1}^n, with a witness when not.
        externals: the external patterns assumed.
        uncovered_excluded: labels left out of the cover (negated or contradictory conditions).
    """

    duplicates: list[list[str]]
    never_fire: list[tuple[str, str]]
    cover: CoverResult
    externals: tuple[str, ...]
    uncovered_excluded: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """No duplicates and no production that can never fire."""
        return not self.duplicates and not self.never_fire

    def to_json(self) -> dict[str, Any]:
        """The report as a JSON object."""
        return {
            "ok": self.ok,
            "duplicates": self.duplicates,
            "never_fire": [{"label": lab, "condition": c} for lab, c in self.never_fire],
            "covers": self.cover.covered,
            "uncovered_witness": self.cover.witness,
            "externals": list(self.externals),
            "cover_excluded": self.uncovered_excluded,
        }


def intersect(patterns: Iterable[str]) -> str | None:
    """The pattern matched exactly by messages matching all ``patterns``; ``None`` if contradictory."""
    out: list[str] | None = None
    for p in patterns:
        if out is None:
            out = list(p)
            continue
        for i, ch in enumerate(p):
            if ch == "*":
                continue
            if out[i] == "*":
                out[i] = ch
            elif out[i] != ch:
                return None
    return "".join(out) if out is not None else None


def _compatible(cond: Condition, pattern: tuple[int, int]) -> bool:
    mask, value = pattern
    return ((cond.mask & mask) & (cond.value ^ value)) == 0


def _blocking_condition(p: Production, possible: list[tuple[int, int]]) -> Condition | None:
    for c in p.conditions:
        if not c.negated and not any(_compatible(c, e) for e in possible):
            return c
    return None


def check_productions(ps: ProductionSet, externals: Iterable[str] | None = None) -> CheckReport:
    """Run the static checks on ``ps``.

    Args:
        ps: the production set.
        externals: patterns of possible external messages; defaults to the set's ``external`` headers.
    """
    ext = tuple(externals) if externals is not None else ps.externals
    groups: dict[tuple[frozenset[Condition], str], list[str]] = {}
    for p in ps:
        groups.setdefault((frozenset(p.conditions), p.action), []).append(p.label)
    duplicates = [labels for labels in groups.values() if len(labels) > 1]
    possible = [mask_value(a) for a in {p.action for p in ps}] + [mask_value(e) for e in ext]
    never = []
    for p in ps:
        blocked = _blocking_condition(p, possible)
        if blocked is not None:
            never.append((p.label, str(blocked)))
    patterns, excluded = [], []
    for p in ps:
        single = intersect(c.pattern for c in p.conditions) if not any(c.negated for c in p.conditions) else None
        if single is None:
            excluded.append(p.label)
        else:
            patterns.append(single)
    return CheckReport(duplicates, never, covers(patterns, ps.width), ext, excluded)


@dataclass(frozen=True)
class Contradiction:
    """Two productions whose actions are contradictory commands and that can fire together."""

    first: str
    second: str
    first_command: str
    second_command: str

    def to_json(self) -> dict[str, str]:
        """``{"first", "second", "first_command", "second_command"}``."""
        return {
            "first": self.first,
            "second": self.second,
            "first_command": self.first_command,
            "second_command": self.second_command,
        }


def _within(inner: Condition, outer: Condition) -> bool:
    """Every message matching ``inner`` matches ``outer``."""
    return (outer.mask & ~inner.mask) == 0 and (inner.value & outer.mask) == outer.value


def _exclusive(a: Production, b: Production) -> bool:
    """When ``a`` fires some message matches each positive condition, which may switch ``b`` off."""
    for x, y in ((a, b), (b, a)):
        for c in x.conditions:
            if not c.negated and any(d.negated and _within(c, d) for d in y.conditions):
                return True
    return False


def contradictory_productions(
    ps: ProductionSet, command_of: Callable[[str], object | None], externals: Iterable[str] | None = None
) -> list[Contradiction]:
    """Pairs of productions that can post contradictory commands in the same step.

    Args:
        ps: the production set.
        command_of: maps an action to its :class:`~mrcps.mrc.commands.RobotCommand`, or ``None``
            when it is not a control message (or has no command).
        externals: possible external patterns, as for :func:`check_productions`.
    """
    from mrcps.mrc.conflicts import conflicting

    ext = tuple(externals) if externals is not None else ps.externals
    possible = [mask_value(a) for a in {p.action for p in ps}] + [mask_value(e) for e in ext]
    live = [(p, command_of(p.action)) for p in ps if _blocking_condition(p, possible) is None]
    out = []
    for (a, ca), (b, cb) in combinations([(p, c) for p, c in live if c is not None], 2):
        if conflicting(ca, cb) and not _exclusive(a, b):  # type: ignore[arg-type]
            out.append(Contradiction(a.label, b.label, str(ca), str(cb)))
    return out

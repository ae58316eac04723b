"""Interpretation conflicts between robot control commands (paper §II: exogenous to the system).

Messages never conflict on the list; their *interpretations* can. When one step
gives one robot commands that contradict each other, a resolver decides.

Contradictory pairs (:func:`conflicting`):

* any two different commands that turn the vision vector: LEFT, RIGHT, TURN, ALIGN, SCAN;
* HALT with MOVE or FAST, and MOVE with FAST;
* COUPLE with UNCOUPLE; UNCOUPLE with MOVE or FAST (it needs a halted robot, they a coupled one);
* SCAN with MOVE or FAST (SCAN needs a halted robot);
* EXECUTE n with EXECUTE m (n ≠ m), and GRASP with EXECUTE (one arm).

Resolvers:

``precedence`` (default)
    commands are taken in :data:`PRECEDENCE` order, in which avoiding danger wins
    (HALT, then TURN, beat ALIGN, LEFT, RIGHT and motion; a purposeful ALIGN beats an idle
    LEFT or RIGHT), and each is kept unless it contradicts one already kept:
    HALT, TURN, ALIGN, LEFT, RIGHT, SCAN, COUPLE, UNCOUPLE, FAST, MOVE, GRASP, EXECUTE.
``priority``
    the same, but ordered by the priority of the production that posted each command
    first (highest wins), precedence breaking ties.
``refuse``
    every command that takes part in a conflict is dropped.

The commands that remain run in :data:`EXECUTION_ORDER`: stop, set the coupling, turn
the camera (and with it a coupled course), use the arm, then start moving along the
new course.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from itertools import combinations

from mrcps.errors import ConfigError
from mrcps.mrc.commands import Command, RobotCommand

__all__ = ["EXECUTION_ORDER", "PRECEDENCE", "RESOLVERS", "Conflict", "conflicting", "resolve"]

C = Command
PRECEDENCE = (
    C.HALT,
    C.TURN,
    C.ALIGN,
    C.LEFT,
    C.RIGHT,
    C.SCAN,
    C.COUPLE,
    C.UNCOUPLE,
    C.FAST,
    C.MOVE,
    C.GRASP,
    C.EXECUTE,
    C.SHOW,
    C.IMAGE,
)
EXECUTION_ORDER = (
    C.HALT,
    C.COUPLE,
    C.UNCOUPLE,
    C.SCAN,
    C.TURN,
    C.LEFT,
    C.RIGHT,
    C.ALIGN,
    C.GRASP,
    C.EXECUTE,
    C.MOVE,
    C.FAST,
    C.SHOW,
    C.IMAGE,
)
RESOLVERS = ("precedence", "priority", "refuse")

_VISION = {C.LEFT, C.RIGHT, C.TURN, C.ALIGN, C.SCAN}
_PAIRS = {
    frozenset(p)
    for p in [
        (C.HALT, C.MOVE),
        (C.HALT, C.FAST),
        (C.MOVE, C.FAST),
        (C.COUPLE, C.UNCOUPLE),
        (C.UNCOUPLE, C.MOVE),
        (C.UNCOUPLE, C.FAST),
        (C.SCAN, C.MOVE),
        (C.SCAN, C.FAST),
        (C.GRASP, C.EXECUTE),
    ]
}


def conflicting(a: RobotCommand, b: RobotCommand) -> bool:
    """Whether two commands for one robot in one step contradict each other."""
    if a == b:
        return False
    if a.kind is C.EXECUTE and b.kind is C.EXECUTE:
        return True
    if a.kind in _VISION and b.kind in _VISION:
        return True
    return frozenset((a.kind, b.kind)) in _PAIRS


@dataclass(frozen=True)
class Conflict:
    """Two contradictory commands and which of them survived."""

    commands: tuple[RobotCommand, RobotCommand]
    kept: tuple[RobotCommand, ...]

    def to_json(self) -> dict[str, object]:
        """``{"commands": [a, b], "kept": [...]}``."""
        return {"commands": [str(c) for c in self.commands], "kept": [str(c) for c in self.kept]}


def _rank(c: RobotCommand) -> tuple[int, int]:
    return PRECEDENCE.index(c.kind), c.n or 0


def resolve(
    commands: Sequence[RobotCommand], resolver: str = "precedence", priorities: Mapping[RobotCommand, int] | None = None
) -> tuple[list[RobotCommand], list[Conflict]]:
    """Resolve one robot's commands for one step.

    Args:
        commands: the commands (duplicates are merged).
        resolver: ``precedence``, ``priority`` or ``refuse``.
        priorities: for ``priority``, each command's posting priority (default 0).

    Returns:
        The commands to run, in :data:`EXECUTION_ORDER`, and the conflicts found.

    Raises:
        ConfigError: an unknown resolver.
    """
    if resolver not in RESOLVERS:
        raise ConfigError(f"unknown conflict resolver {resolver!r}: expected one of {', '.join(RESOLVERS)}")
    unique = list(dict.fromkeys(commands))
    pairs = [(a, b) for a, b in combinations(sorted(unique, key=_rank), 2) if conflicting(a, b)]
    if resolver == "refuse":
        involved = {c for pair in pairs for c in pair}
        kept = [c for c in unique if c not in involved]
    else:
        prio = priorities or {}
        if resolver == "priority":
            order = sorted(unique, key=lambda c: (-prio.get(c, 0), *_rank(c)))
        else:
            order = sorted(unique, key=_rank)
        kept = []
        for c in order:
            if not any(conflicting(c, k) for k in kept):
                kept.append(c)
    kept_set = set(kept)
    conflicts = [Conflict(pair, tuple(c for c in pair if c in kept_set)) for pair in pairs]
    kept.sort(key=lambda c: (EXECUTION_ORDER.index(c.kind), c.n or 0))
    return kept, conflicts

"""Contradictory robot control commands, found statically (``mrcps check``; paper §III, Table 1).

Two productions of one robot contradict each other when their actions are control messages
whose commands conflict (:func:`mrcps.mrc.conflicts.conflicting`, e.g. HALT and FAST) and both
can fire in the same step: each can fire at all (:func:`mrcps.analysis.check.blocking_condition`)
and neither is switched off by a message the other needs (a positive condition of one inside a
negated condition of the other).

Each pair is a ``contradictory-commands`` finding of severity *note*: "Interpretation conflict
resolution is, however, exogenous to the production system" (§II), the system's conflict
resolver (:mod:`mrcps.mrc.conflicts`) decides every step, and the paper's own program (§IV)
holds seven such pairs by design.

A ``.prs`` file read as a plain rule file may still be run as a robot-relative program
(``mrcps sim --program``, a system file): :func:`ownership_findings` reports, as
``unowned-segment`` *errors*, every action the program loader would refuse there, from the same
ownership table (:data:`~mrcps.mrc.tags.SEGMENT_WRITERS`).

Examples:
    >>> from mrcps.rulefile import parse_rules
    >>> ps = parse_rules("external 00***\\nstop: 00011 / 10000\\nflee: 00*11 / 10011\\n")
    >>> [c.to_json() for c in contradictory_productions(ps, program_command_reader(ps.width, "default"))]
    [{'first': 'stop', 'second': 'flee', 'first_command': 'HALT', 'second_command': 'FAST'}]
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

from mrcps.analysis.check import Finding, Severity, blocking_conditions, finding_kind
from mrcps.limits import MAX_CONTRADICTIONS
from mrcps.mrc.commands import Codebook, RobotCommand
from mrcps.mrc.conflicts import conflicting
from mrcps.mrc.tags import SECONDARY, SECONDARY_BITS, SEGMENT_WRITERS, WRITERS, writes
from mrcps.production import Condition, Production, ProductionSet

__all__ = [
    "CONTRADICTORY",
    "CommandReader",
    "Contradiction",
    "command_reader",
    "contradictory_productions",
    "ownership_findings",
    "program_command_reader",
]

#: maps an action to the robot control command it issues, or ``None`` (not a control message)
CommandReader = Callable[[str], RobotCommand | None]

CONTRADICTORY = finding_kind(
    "contradictory-commands", Severity.NOTE, "two productions can post conflicting commands in one step (§II)"
)
UNOWNED = finding_kind(
    "unowned-segment",
    Severity.ERROR,
    "as a robot program, an action in a segment the robot may not write (§3.2): the program loader refuses it",
)
_KIND_OF_FIELD = {field: kind for kind, field in SECONDARY.items()}


def ownership_findings(ps: ProductionSet) -> list[Finding]:
    """Each production of ``ps``, read as a robot-relative program (2 segment bits, then the
    payload), whose action lies in a segment the robot may not write: what the program loader
    refuses (:mod:`mrcps.mrc.program`), as ``unowned-segment`` errors. Empty for a set of width
    2 or less, which is no robot program.

    Examples:
        >>> from mrcps.rulefile import parse_rules
        >>> found = ownership_findings(parse_rules("a: 00011 / 00111\\nb: 00111 / 10000\\n"))
        >>> [(f.code, f.labels) for f in found]
        [('unowned-segment', ('a',))]
        >>> print(found[0].why[:71])
        as a robot program, a's action 00111 is in the robot's own external seg
    """
    if ps.width <= SECONDARY_BITS:
        return []
    out = []
    for p in ps:
        field = p.action[:SECONDARY_BITS]
        kind = _KIND_OF_FIELD[field]
        if not writes("robot", kind):
            out.append(
                UNOWNED.at(
                    f"as a robot program, {p.label}'s action {p.action} is in the robot's own {kind} segment "
                    f"({field}…), which only {WRITERS[SEGMENT_WRITERS[kind]]} writes (paper §3.2): mrcps sim and "
                    "system files refuse it (--plain checks the file as a plain rule file only)",
                    [p.label],
                )
            )
    return out


@dataclass(frozen=True)
class Contradiction:
    """Two productions whose actions are contradictory commands and that can fire together."""

    first: str
    second: str
    first_command: str
    second_command: str

    def finding(self) -> Finding:
        """This pair as a ``contradictory-commands`` finding (a note: the resolver decides, §II)."""
        return CONTRADICTORY.at(
            f"{self.first} ({self.first_command}) and {self.second} ({self.second_command}) can post "
            "contradictory commands in one step; the conflict resolver decides",
            (self.first, self.second),
        )

    def to_json(self) -> dict[str, str]:
        """``{"first", "second", "first_command", "second_command"}``."""
        return {
            "first": self.first,
            "second": self.second,
            "first_command": self.first_command,
            "second_command": self.second_command,
        }


def command_reader(control_prefix: str, book: Codebook, payload: int) -> CommandReader:
    """The command of an action in the control segment ``control_prefix`` (tags), read with ``book``.

    Args:
        control_prefix: the tag bits of the robot's control segment (primary and secondary tag).
        book: the robot's codebook.
        payload: the system's payload width; the command code is the action's last ``payload`` bits.
    """

    def read(action: str) -> RobotCommand | None:
        return book.command(action[-payload:]) if action.startswith(control_prefix) else None

    return read


def program_command_reader(width: int, codebook: str = "default") -> CommandReader:
    """The command reader of a robot-relative program of ``width`` bits (2 segment bits, then the payload).

    A program too narrow for the named codebook (``default`` needs 3 payload bits, ``full`` 4) has
    no commands: the reader answers ``None``.
    """
    payload = width - 2
    if payload < (3 if codebook == "default" else 4):
        return lambda _action: None
    return command_reader(SECONDARY["control"], Codebook.named(codebook, payload), payload)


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
    ps: ProductionSet,
    command_of: CommandReader,
    externals: Iterable[str] | None = None,
    *,
    limit: int = MAX_CONTRADICTIONS,
    blocked: Sequence[Condition | None] | None = None,
) -> list[Contradiction]:
    """Pairs of productions that can post contradictory commands in the same step.

    The productions are grouped by the command they issue (a codebook has a handful), and only
    groups of conflicting commands are paired, so the cost is ``O(P)`` plus the pairs examined;
    at most ``limit`` pairs are listed (in file order when there are no more than that).

    Args:
        ps: the production set (one robot's).
        command_of: maps an action to its :class:`~mrcps.mrc.commands.RobotCommand`, or ``None``
            when it is not a control message (or has no command); see :func:`command_reader`.
        externals: possible external patterns, as for :func:`~mrcps.analysis.check.check_productions`.
        limit: the most contradictions returned.
        blocked: :func:`~mrcps.analysis.check.blocking_conditions` of ``ps`` and ``externals``,
            when already known (:attr:`~mrcps.analysis.check.CheckReport.blocked`).
    """
    ext = tuple(externals) if externals is not None else ps.externals
    groups: dict[RobotCommand, list[tuple[int, Production]]] = {}
    commands: dict[str, RobotCommand | None] = {}
    if blocked is None or len(blocked) != len(ps):
        blocked = blocking_conditions(ps, ext)
    for i, (p, blocker) in enumerate(zip(ps, blocked, strict=True)):
        if p.action not in commands:
            commands[p.action] = command_of(p.action)
        command = commands[p.action]
        if command is not None and blocker is None:
            groups.setdefault(command, []).append((i, p))
    found: list[tuple[int, int, Contradiction]] = []
    kinds = list(groups)
    for x, ca in enumerate(kinds):
        for cb in kinds[x + 1 :]:
            if not conflicting(ca, cb):
                continue
            for i, a in groups[ca]:
                for j, b in groups[cb]:
                    if not _exclusive(a, b):
                        first, second = ((i, a, ca), (j, b, cb)) if i < j else ((j, b, cb), (i, a, ca))
                        found.append(
                            (
                                first[0],
                                second[0],
                                Contradiction(first[1].label, second[1].label, str(first[2]), str(second[2])),
                            )
                        )
                        if len(found) >= limit:
                            return [c for *_, c in sorted(found, key=lambda f: f[:2])]
    return [c for *_, c in sorted(found, key=lambda f: f[:2])]

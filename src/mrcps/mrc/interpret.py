"""Interpreting control messages: each robot's codebook, its conflicts, its commands (§3.3).

A robot's control messages on the new list (its control segment, read from the tag bits of all
messages at once by :class:`~mrcps.mrc.tags.TagLayout`) are translated by its codebook into
robot control commands; interpretation conflicts are resolved (:mod:`mrcps.mrc.conflicts`) and
the commands applied to the robot's state model (:mod:`mrcps.mrc.robot`), refusals and
conflicts recorded. Only robots with control messages do any work: interpretation is O(r + m)
a step, and a robot's plan for a set of payloads is cached (the same codes mean the same).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mrcps.message_list import rows_to_ints
from mrcps.mrc.commands import Codebook, RobotCommand
from mrcps.mrc.conflicts import Conflict, resolve
from mrcps.mrc.records import RobotStep
from mrcps.mrc.robot import Outcome, Robot, Surroundings
from mrcps.mrc.tags import KIND_CODES, TagLayout

__all__ = ["Interpreter", "default_codebook"]

_CONTROL = KIND_CODES["control"]
_PLANS_KEPT = 4096  # cached plans, cleared beyond
_SHORT = 64  # lists of ints up to this long are read message by message, longer ones as arrays


@dataclass(frozen=True)
class _Plan:
    """One robot's interpretation of a set of control payloads (cached: the same codes mean the same)."""

    kept: tuple[RobotCommand, ...]
    unknown: tuple[Outcome, ...]
    conflicts: tuple[Conflict, ...]
    names: list[str]
    cacheable: bool = True


class Interpreter:
    """The robots' codebooks and conflict resolver: control messages → commands, for all robots.

    Args:
        layout: the system's tag layout.
        codebooks: robot ``k``'s (1…r) codebook at index ``k - 1``.
        conflicts: the resolver: ``precedence``, ``priority`` or ``refuse``.
    """

    def __init__(self, layout: TagLayout, codebooks: Sequence[Codebook], conflicts: str) -> None:
        self.layout = layout
        self.conflicts = conflicts
        tables: dict[int, dict[int, RobotCommand]] = {}
        for book in codebooks:
            tables.setdefault(id(book), {int(code, 2): cmd for code, cmd in book.items()})
        self._decode = [tables[id(book)] for book in codebooks]
        self._book_of = [id(book) for book in codebooks]
        self._plans: dict[tuple[int, tuple[int, ...]], _Plan] = {}
        # a control message's tag (TagLayout.tags_of) -> its robot (1…r): short lists are read by lookup
        tags = layout.tags_of(layout.encode_many(np.arange(1, layout.robots + 1), _CONTROL, 0)).tolist()
        self._control_tag = dict(zip(tags, range(1, layout.robots + 1), strict=True))

    def controls(self, messages: Any) -> list[tuple[int, tuple[int, ...]]]:
        """Control payloads among ``messages`` (engine rows or ints), by robot (1…r, ascending),
        read from the tag bits of all messages at once; each robot's payloads come together, ascending."""
        layout = self.layout
        if isinstance(messages, np.ndarray) and messages.shape[1] == 1:
            v = messages[:, 0]
        else:
            ints = rows_to_ints(messages) if isinstance(messages, np.ndarray) else messages
            if len(ints) <= _SHORT:
                return self._short_controls(ints)
            v = np.array(ints, dtype=np.uint64 if layout.width <= 64 else object)
        v = np.sort(v[layout.kinds_of(v) == _CONTROL])
        robot = layout.robots_of(v)
        keep = (robot > 0) & (robot <= layout.robots)  # a primary tag above r names no robot
        robot = robot[keep]
        if not len(robot):
            return []
        codes = layout.payloads_of(v[keep]).tolist()
        starts = np.flatnonzero(np.diff(robot, prepend=-1))
        bounds = [*starts.tolist(), len(codes)]
        return [(r, tuple(codes[a:b])) for r, a, b in zip(robot[starts].tolist(), bounds, bounds[1:], strict=False)]

    def _short_controls(self, ints: Sequence[int]) -> list[tuple[int, tuple[int, ...]]]:
        """:meth:`controls` of a short list of ints, one tag lookup a message (no array set-up)."""
        robot_of, k = self._control_tag, self.layout.payload
        low = (1 << k) - 1  # the payload (TagLayout.payloads_of)
        out: dict[int, list[int]] = {}
        for m in ints:
            robot = robot_of.get(m >> k)  # the tag (TagLayout.tags_of)
            if robot is not None:
                out.setdefault(robot, []).append(m & low)
        return [(robot, tuple(sorted(codes))) for robot, codes in sorted(out.items())]

    def commands_in(self, messages: Sequence[int]) -> dict[int, tuple[RobotCommand, ...]]:
        """The commands the control messages among ``messages`` give robot ``k`` (1…r, the key),
        after conflict resolution; nothing is applied and no random number is drawn. With the
        ``priority`` resolver, precedence decides here (the posters' ranks are not known)."""
        out: dict[int, tuple[RobotCommand, ...]] = {}
        for robot, codes in self.controls(list(messages)):
            plan = self._plan(robot - 1, codes, None)
            if not plan.cacheable:
                plan = self._plan(robot - 1, codes, {})
            if plan.kept:
                out[robot] = plan.kept
        return out

    def interpret(
        self,
        messages: Any,
        robots: Sequence[Robot],
        names: Sequence[str],
        env: Surroundings,
        priorities: Callable[[], dict[int, int]],
    ) -> dict[int, RobotStep]:
        """Apply the commands of the control messages among ``messages`` (engine rows or ints) to
        ``robots`` (robot ``k`` at index ``k - 1``); return the steps of the robots that had
        control messages, keyed by robot (1…r).

        Args:
            messages: the new list.
            robots: the robots' state models.
            names: the robots' names.
            env: what the robots sense.
            priorities: each posted message's priority, asked only when the ``priority`` resolver
                must choose between several commands.
        """
        acted: dict[int, RobotStep] = {}
        priority_of: dict[int, int] | None = None
        plans, book_of = self._plans, self._book_of
        for robot, codes in self.controls(messages):
            j = robot - 1  # the robot's index in the arrays
            key = (book_of[j], codes)
            plan = plans.get(key)
            if plan is None:
                plan = self._plan(j, codes, None)
                if plan.cacheable:
                    if len(plans) > _PLANS_KEPT:
                        plans.clear()
                    plans[key] = plan
            if not plan.cacheable:  # several commands under the priority resolver: the posters' priorities decide
                if priority_of is None:
                    priority_of = priorities()
                posted = self.layout.encode_many(robot, _CONTROL, np.array(codes, dtype=self.layout.dtype)).tolist()
                plan = self._plan(j, codes, {c: priority_of.get(int(m), 0) for c, m in zip(codes, posted, strict=True)})
            apply = robots[j].apply
            outcomes = [apply(c, env) for c in plan.kept]
            if plan.unknown:
                outcomes[:0] = plan.unknown
            acted[robot] = RobotStep(robot, names[j], [], list(plan.names), outcomes, list(plan.conflicts))
        return acted

    def _plan(self, j: int, codes: tuple[int, ...], code_priority: dict[int, int] | None) -> _Plan:
        """What robot ``j + 1``'s control payloads ``codes`` ask for: commands, unknown codes, conflicts."""
        table, k = self._decode[j], self.layout.payload
        commands: list[RobotCommand] = []
        unknown: list[Outcome] = []
        priorities: dict[RobotCommand, int] = {}
        for code in codes:
            cmd = table.get(code)
            if cmd is None:
                bits = format(code, f"0{k}b")
                unknown.append(
                    Outcome(None, False, f"no command in the codebook for control payload {bits}", code=bits)
                )
                continue
            commands.append(cmd)
            if code_priority is not None:
                p = code_priority.get(code, 0)
                priorities[cmd] = max(priorities.get(cmd, p), p)
        if self.conflicts == "priority" and code_priority is None and len(set(commands)) > 1:
            return _Plan((), (), (), [], cacheable=False)
        kept, conflicts = resolve(commands, self.conflicts, priorities or None)
        return _Plan(tuple(kept), tuple(unknown), tuple(conflicts), [str(c) for c in kept])


def default_codebook(payload: int) -> Codebook:
    """The codebook a robot without one gets: the default for 3 payload bits or more, else none."""
    return Codebook.default(payload) if payload >= 3 else Codebook({}, payload)

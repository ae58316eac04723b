"""What the multi-robot system records of a step: each robot's step and the step record (§3.1).

An :class:`MRCStepRecord` is the core :class:`~mrcps.trace.StepRecord` plus what each robot did:
it is built complete by :class:`~mrcps.mrc.system.MRCSystem` once the step's commands are
interpreted, never patched after.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

from mrcps.mrc.conflicts import Conflict
from mrcps.mrc.robot import Outcome
from mrcps.trace import StepRecord

__all__ = ["MRCStepRecord", "RobotStep"]


@dataclass(slots=True)
class RobotStep:
    """What one robot did in one step.

    Attributes:
        index: the robot (1…r).
        name: its name.
        fired: the labels of its productions that fired.
        commands: the commands it was given, after conflict resolution.
        outcomes: what applying each did (refusals included), unknown control payloads first.
        conflicts: the interpretation conflicts resolved.
    """

    index: int
    name: str
    fired: list[str]
    commands: list[str]
    outcomes: list[Outcome]
    conflicts: list[Conflict]

    def to_json(self) -> dict[str, Any]:
        """``{"name", "fired", "commands", "refused", "conflicts"}``."""
        return {
            "name": self.name,
            "fired": self.fired,
            "commands": self.commands,
            "refused": [{"command": o.name, "reason": o.reason} for o in self.outcomes if not o.applied],
            "conflicts": [c.to_json() for c in self.conflicts],
        }


class MRCStepRecord(StepRecord):
    """A step record with what each robot did.

    ``robots`` lists every robot's :class:`RobotStep` (index order, built when first asked);
    ``acted`` holds only the robots that had control messages this step (keyed 0-based: robot
    ``k`` is key ``k - 1``), which is what a world with a thousand robots iterates.

    Args:
        step: as :class:`~mrcps.trace.StepRecord`'s.
        width: likewise.
        count: likewise.
        values: likewise.
        fired: likewise.
        labels: likewise.
        dropped: likewise.
        external: likewise.
        drew_random: likewise.
        satisfied: likewise.
        fired_by: gives each robot's fired labels, in robot order.
        names: each robot's name, in robot order.
        acted: the steps of the robots that had control messages (keyed 0-based).
    """

    acted: dict[int, RobotStep]

    def __init__(
        self,
        step: int,
        width: int,
        count: int,
        values: Callable[[], Sequence[int]],
        fired: Callable[[], Iterable[int]],
        labels: Sequence[str],
        dropped: Sequence[int],
        external: Callable[[], Iterable[int]],
        drew_random: bool,
        *,
        satisfied: Callable[[], Iterable[int]] | None = None,
        fired_by: Callable[[], list[list[str]]],
        names: Sequence[str],
        acted: dict[int, RobotStep],
    ) -> None:
        super().__init__(step, width, count, values, fired, labels, dropped, external, drew_random, satisfied=satisfied)
        self._fired_by = fired_by
        self._names = names
        self.acted = acted

    @cached_property
    def robots(self) -> list[RobotStep]:
        """Every robot's step, in index order."""
        fired = self._fired_by()
        out = []
        for j, name in enumerate(self._names):
            done = self.acted.get(j)
            if done is None:
                out.append(RobotStep(j + 1, name, fired[j], [], [], []))
            else:
                done.fired = fired[j]
                out.append(done)
        return out

    def to_json(self) -> dict[str, Any]:
        """The core record plus ``"robots": {"1": {...}, …}``."""
        out = super().to_json()
        out["robots"] = {str(r.index): r.to_json() for r in self.robots}
        return out

"""What the multi-robot system records of a step: each robot's step and the step record (§3.1).

An :class:`MRCStepRecord` is the core :class:`~mrcps.trace.StepRecord` plus what each robot did:
it is built complete by :class:`~mrcps.mrc.system.MRCSystem` once the step's commands are
interpreted, never patched after.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from mrcps.mrc.conflicts import Conflict
from mrcps.mrc.robot import Outcome
from mrcps.trace import ListMade, StepRecord

__all__ = ["MRCStepRecord", "Recorder", "RobotStep"]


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
    ``acted`` holds only the robots that had control messages this step (robot ``k``, 1…r, is
    key ``k``), which is what a world with a thousand robots iterates.

    Args:
        core: :class:`~mrcps.trace.StepRecord`'s arguments (a record is built by
            :meth:`~mrcps.trace.StepRecord.of` from the step's :class:`~mrcps.trace.ListMade`).
        fired_by: gives each robot's fired labels, in robot order.
        names: each robot's name, in robot order.
        acted: the steps of the robots that had control messages (keyed by robot, 1…r).
        options: :class:`~mrcps.trace.StepRecord`'s keyword arguments.
    """

    acted: dict[int, RobotStep]

    def __init__(
        self,
        *core: Any,
        fired_by: Callable[[], list[list[str]]],
        names: Sequence[str],
        acted: dict[int, RobotStep],
        **options: Any,
    ) -> None:
        super().__init__(*core, **options)
        self._fired_by = fired_by
        self._names = names
        self.acted = acted

    @cached_property
    def robots(self) -> list[RobotStep]:
        """Every robot's step, in index order."""
        fired = self._fired_by()
        out = []
        for j, name in enumerate(self._names):
            done = self.acted.get(j + 1)
            if done is None:
                out.append(RobotStep(j + 1, name, fired[j], [], [], []))
            else:  # the interpreter's step, with the labels that fired (a copy: acted stays as built)
                out.append(dataclasses.replace(done, fired=fired[j]))
        return out

    def to_json(self) -> dict[str, Any]:
        """The core record plus ``"robots": {"1": {...}, …}``."""
        out = super().to_json()
        out["robots"] = {str(r.index): r.to_json() for r in self.robots}
        return out


class Recorder:
    """Builds a step's :class:`MRCStepRecord`, complete, from the engine's
    :class:`~mrcps.trace.ListMade` and the robots' interpreted steps.

    Args:
        labels: every production's label, in the whole set's order.
        owner: each production's robot, 0-based (an array).
        offsets: where robot ``k``'s productions begin (index ``k - 1``; one more entry, the size).
        names: each robot's name, in robot order.
    """

    def __init__(self, labels: Sequence[str], owner: np.ndarray, offsets: np.ndarray, names: Sequence[str]) -> None:
        self.labels, self.owner, self.offsets, self.names = labels, owner, offsets, names
        self._index: dict[str, int] | None = None

    def matched(self, made: ListMade, acted: dict[int, RobotStep]) -> MRCStepRecord:
        """The record of a list matched by the system itself."""
        return MRCStepRecord.of(
            made,
            self.labels,
            fired_by=lambda: self._fired_by_robot(made.satisfied()),
            names=self.names,
            acted=acted,
        )

    def posted(
        self, made: ListMade, fired: Sequence[Sequence[str] | None], acted: dict[int, RobotStep]
    ) -> MRCStepRecord:
        """The record of a list made from robot processors' posts: ``fired[k - 1]`` the labels robot
        ``k``'s processor reported (``None``: absent)."""
        posted = [list(f) if f else [] for f in fired]
        labels = [label for f in posted for label in f]
        return MRCStepRecord.of(
            made,
            labels,
            fired=lambda: range(len(labels)),
            satisfied=lambda: self._posted_satisfied(posted),
            fired_by=lambda: posted,
            names=self.names,
            acted=acted,
        )

    def _posted_satisfied(self, posted: list[list[str]]) -> list[int]:
        """Indices into the whole set of the labels the processors reported, each its own robot's (a
        processor running a program of its own reports labels the set does not have: left out)."""
        if self._index is None:
            self._index = {label: i for i, label in enumerate(self.labels)}
        index, owner = self._index, self.owner
        out = []
        for j, labels in enumerate(posted):
            for label in labels:
                i = index.get(label)
                if i is not None and owner[i] == j:
                    out.append(i)
        return sorted(out)

    def _fired_by_robot(self, fired: Sequence[int]) -> list[list[str]]:
        idx = [int(i) for i in fired]
        labels = self.labels
        names = [labels[i] for i in idx]
        cuts = np.searchsorted(np.array(idx, dtype=np.int64), self.offsets[1:-1]).tolist()
        bounds = [0, *cuts, len(names)]
        return [names[a:b] for a, b in itertools.pairwise(bounds)]

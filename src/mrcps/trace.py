"""Trace records: what each step did (paper §II, steps 2–4), built lazily.

A :class:`StepRecord` keeps references to the engine's own data and turns them
into bit strings and labels only when asked, so a run that prints nothing pays
nothing for its trace. ``to_json()`` gives the stable ``--json`` line::

    {"step": t, "messages": [...], "fired": [...], "dropped": [...], "external": [...]}

and :class:`EndRecord` the closing line (a record is built from the engine's :class:`ListMade`, the
step's new list before any record)::

    {"end": "halt"|"cycle"|"fixed_point"|"max_steps", "step": t, "period": p, "cycle_start": s}
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any, Self, TextIO

import numpy as np

from mrcps.bits import to_bits
from mrcps.message_list import Rows, ints_to_rows, rows_to_ints

if TYPE_CHECKING:
    from mrcps.selection import Candidate

__all__ = ["END_REASONS", "EndRecord", "ListMade", "StepRecord", "write_jsonl"]

END_REASONS = ("halt", "cycle", "fixed_point", "max_steps")


class StepRecord:
    """One step of a run: the list it produced and how.

    Attributes:
        step: the step number (0 is the initial list).
        count: the number of messages on the new list.
        drew_random: whether capacity selection drew random numbers for this list.

    Args:
        step: the step number.
        width: the message width.
        count: the number of messages on the new list.
        values: gives the new list's messages as ints (called when first asked).
        fired: gives the indices into ``labels`` of the productions that fired.
        labels: the labels ``fired`` indexes.
        dropped: the messages that did not fit.
        external: gives the outside world's messages for this list.
        drew_random: whether capacity selection drew random numbers.
        satisfied: gives the indices into the system's set of the productions that fired, when
            they are not ``fired``'s (a step merged from robot processors' posts, whose ``labels``
            are the labels they reported); default ``fired``.
    """

    __slots__ = (
        "__dict__",
        "_dropped",
        "_external",
        "_fired",
        "_labels",
        "_satisfied",
        "_values",
        "_width",
        "count",
        "drew_random",
        "step",
    )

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
    ) -> None:
        self.step = step
        self._width = width
        self.count = count
        self._values = values
        self._fired = fired
        self._labels = labels
        self._dropped = dropped
        self._external = external
        self.drew_random = drew_random
        self._satisfied = satisfied if satisfied is not None else fired

    @classmethod
    def of(
        cls,
        made: ListMade,
        labels: Sequence[str],
        *,
        fired: Callable[[], Iterable[int]] | None = None,
        satisfied: Callable[[], Iterable[int]] | None = None,
        **extra: Any,
    ) -> Self:
        """The record of the list ``made``, complete: the one way every system builds one (a
        subclass's own fields are ``extra``, passed on to its constructor).

        Args:
            made: the step's new list, as the engine made it.
            labels: the labels ``fired`` indexes.
            fired: gives the indices into ``labels`` of the productions that fired (default: the
                productions ``made`` says the previous list satisfied).
            satisfied: as the constructor's (default ``fired``).
            extra: a subclass's own constructor arguments.

        Examples:
            >>> from mrcps.rulefile import parse_rules
            >>> from mrcps.system import ProductionSystem
            >>> system = ProductionSystem(parse_rules("00011 / 10000\\n"))
            >>> _ = system.start(["00011"])
            >>> StepRecord.of(system.advance(), system.labels).fired
            ['p1']
        """
        return cls(
            made.step,
            made.width,
            made.count,
            made.values,
            made.satisfied if fired is None else fired,
            labels,
            made.dropped,
            made.external,
            made.drew_random,
            satisfied=satisfied,
            **extra,
        )

    @cached_property
    def values(self) -> list[int]:
        """The new list's messages as ascending ints."""
        return sorted(self._values())

    @cached_property
    def messages(self) -> list[str]:
        """The new list's messages as ascending bit strings."""
        return [to_bits(v, self._width) for v in self.values]

    @cached_property
    def satisfied(self) -> list[int]:
        """Indices (ascending) of the productions the previous list satisfied, in the system's set."""
        return list(self._satisfied())

    @cached_property
    def fired(self) -> list[str]:
        """Labels of the productions the previous list satisfied, in file order."""
        return [self._labels[i] for i in self._fired()]

    @cached_property
    def dropped(self) -> list[str]:
        """Messages that competed for this list but did not fit, ascending."""
        return [to_bits(v, self._width) for v in sorted(self._dropped)]

    @cached_property
    def external(self) -> list[str]:
        """Distinct messages the outside world posted into this list, ascending."""
        return [to_bits(v, self._width) for v in sorted(set(self._external()))]

    @property
    def empty(self) -> bool:
        """Whether the new list is empty."""
        return self.count == 0

    def to_json(self) -> dict[str, Any]:
        """The record as the stable ``--json`` object."""
        return {
            "step": self.step,
            "messages": self.messages,
            "fired": self.fired,
            "dropped": self.dropped,
            "external": self.external,
        }

    def __repr__(self) -> str:
        return f"StepRecord(step={self.step}, messages={self.messages})"


class ListMade:
    """One step's new list as the engine made it, before any record: what a record is built from,
    and what a system hands to whoever must see the list before its record exists.

    Attributes:
        step: the step number (0 is the initial list).
        width: the message width.
        count: the number of messages on the list.
        state: the list as the engine holds it: ``uint64`` rows (most significant word first) or
            ascending ints.
        dropped: messages that competed for the list but did not fit.
        drew_random: whether capacity selection drew random numbers.
        candidates: the candidates the list was chosen from, when they were made (over capacity,
            or posted elsewhere); ``None`` otherwise.

    Args:
        step: the step number.
        width: the message width.
        state: the list, in the engine's form.
        backend: the engine's backend that holds it (converts it and the satisfied set).
        sat: the satisfied set in the backend's form (``None``: not matched here).
        ext: the outside world's messages, in the engine's form.
        dropped: the messages that did not fit.
        drew_random: whether selection drew random numbers.
        candidates: the candidates, when made.
    """

    __slots__ = ("_backend", "_ext", "_sat", "candidates", "count", "drew_random", "dropped", "state", "step", "width")

    def __init__(
        self,
        step: int,
        width: int,
        state: Any,
        backend: Any,
        sat: Any,
        ext: Any,
        dropped: list[int],
        drew_random: bool,
        candidates: Sequence[Candidate] | None,
    ) -> None:
        self.step, self.width, self.state, self.count = step, width, state, len(state)
        self._backend, self._sat, self._ext = backend, sat, ext
        self.dropped, self.drew_random, self.candidates = dropped, drew_random, candidates

    @property
    def matched(self) -> bool:
        """Whether the system matched the previous list (not at step 0, not from posts)."""
        return self._sat is not None

    def values(self) -> Sequence[int]:
        """The list's messages as ascending ints."""
        return self._backend.to_ints(self.state)  # type: ignore[no-any-return]

    def rows(self) -> Rows:
        """The list's messages as ``uint64`` rows (most significant word first)."""
        return self.state if isinstance(self.state, np.ndarray) else ints_to_rows(list(self.state), self.width)

    def satisfied(self) -> Sequence[int]:
        """Indices (ascending) of the productions the previous list satisfied (none unless matched)."""
        return () if self._sat is None else self._backend.sat_indices(self._sat)

    def external(self) -> list[int]:
        """The outside world's messages posted for this list, as given."""
        ext = self._ext
        return rows_to_ints(ext) if isinstance(ext, np.ndarray) else list(ext)


@dataclass(frozen=True)
class EndRecord:
    """How a run ended.

    Attributes:
        end: ``halt`` (empty list), ``cycle``, ``fixed_point`` (cycle of period 1) or ``max_steps``.
        step: the last step run.
        period: cycle length, for ``cycle`` and ``fixed_point``.
        cycle_start: first step of the cycle, for ``cycle`` and ``fixed_point``.
    """

    end: str
    step: int
    period: int | None = None
    cycle_start: int | None = None

    def to_json(self) -> dict[str, Any]:
        """The record as the stable ``--json`` object."""
        return {"end": self.end, "step": self.step, "period": self.period, "cycle_start": self.cycle_start}


def write_jsonl(records: Iterable[StepRecord | EndRecord], out: TextIO) -> None:
    """Write records as JSON lines."""
    for r in records:
        out.write(json.dumps(r.to_json()) + "\n")

"""The one run loop (:class:`Run`) and its cycle detector (:class:`CycleDetector`), for every system.

A run repeats steps until a terminal condition (:meth:`mrcps.system.ProductionSystem.run`):
``halt`` (an empty list and nothing more to post), ``cycle`` / ``fixed_point`` (a list repeats,
checked only once the outside world has finished and only over steps whose selection drew no
random numbers) or ``max_steps``. The core, the multi-robot system, the simulation, the
supervisor (through ``step=``) and learning all run through it. Re-exported by
:mod:`mrcps.system`.
"""

from __future__ import annotations

import gc
import hashlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

from mrcps.errors import ConfigError
from mrcps.message_list import encode_messages
from mrcps.trace import EndRecord, StepRecord
from mrcps.world import OutsideWorld, Posting

if TYPE_CHECKING:
    from mrcps.system import ProductionSystem

__all__ = ["CYCLE_WINDOW", "CycleDetector", "Run", "settled_heap"]


#: lists the cycle detector remembers exactly (by digest) before it falls back to Brent's algorithm
CYCLE_WINDOW = 16_384


def _digest(key: bytes | tuple[int, ...]) -> bytes | tuple[int, ...]:
    """What the detector stores for a list key: a short key itself, else its 128-bit BLAKE2b digest."""
    if isinstance(key, tuple):
        return key if len(key) <= 2 else hashlib.blake2b(repr(key).encode(), digest_size=16).digest()
    return key if len(key) <= 32 else hashlib.blake2b(key, digest_size=16).digest()


class CycleDetector:
    """Detects a repeated list in bounded memory: a window of list digests, then Brent's algorithm.

    The first ``window`` lists after the outside world goes quiet are remembered by a 128-bit
    digest (a short list by its key), so a list that repeats one of them is found at its first
    repetition, with its exact first step and period, as an unbounded dictionary of lists would.
    Past the window, nothing more is stored: Brent's algorithm compares each list with one anchor,
    moved forward at doubling distances, so a cycle entered later is still found, with its exact
    (smallest) period: a cycle of period ``p`` entered ``e`` steps after the window filled is found
    by ``3 * max(e + 1, p)`` steps after the window filled; its reported ``cycle_start`` is then the
    anchor, a step on the cycle (the cycle began at or before it).
    Memory is ``O(window)`` whatever the run's length.

    Args:
        window: lists remembered exactly (default :data:`CYCLE_WINDOW`).

    Examples:
        >>> d = CycleDetector(window=2)
        >>> [d.observe(bytes([k]), t) for t, k in enumerate([1, 2, 3, 4, 5, 4])]
        [None, None, None, None, None, (3, 2)]
        >>> len(d)
        3
    """

    def __init__(self, window: int | None = None) -> None:
        self.window = CYCLE_WINDOW if window is None else window
        if self.window < 0:
            raise ConfigError(f"the cycle window must be >= 0, got {self.window}")
        self._seen: dict[bytes | tuple[int, ...], int] = {}
        self._anchor: bytes | tuple[int, ...] | None = None
        self._anchor_at = 0
        self._power = 1

    def __len__(self) -> int:
        """Lists held: the window's and Brent's anchor."""
        return len(self._seen) + (self._anchor is not None)

    def clear(self) -> None:
        """Forget every list (the outside world posted again)."""
        self._seen.clear()
        self._anchor, self._anchor_at, self._power = None, 0, 1

    def restart(self, key: bytes | tuple[int, ...], t: int) -> None:
        """Forget every list, then remember ``key`` at step ``t`` (a step that drew random numbers)."""
        self.clear()
        self._seen[_digest(key)] = t

    def observe(self, key: bytes | tuple[int, ...], t: int) -> tuple[int, int] | None:
        """See the list ``key`` of step ``t``; return ``(cycle start, period)`` when it repeats."""
        d = _digest(key)
        start = self._seen.get(d)
        if start is not None:
            return start, t - start
        if len(self._seen) < self.window:
            self._seen[d] = t
            return None
        if d == self._anchor:
            return self._anchor_at, t - self._anchor_at
        if self._anchor is None or t - self._anchor_at >= self._power:
            if self._anchor is not None:
                self._power *= 2
            self._anchor, self._anchor_at = d, t
        return None


_frozen_by_runs = False  # whether the heap's permanent generation is a run's doing


@contextmanager
def settled_heap() -> Iterator[None]:
    """Keep the cyclic garbage collector off the objects alive when a run starts (the compiled sets,
    the world, the robots: with a thousand robots, a full collection walking them cost a quarter of
    a step), and give them back to it when the run ends (:func:`gc.freeze`, :func:`gc.unfreeze`).

    Objects made during the run are collected as usual. Each run's start first gives back what an
    earlier run froze (one abandoned before its end, say), so nothing stays frozen past the next
    run; a run that ends gives everything back (a run inside a run ends the outer one's freeze,
    which costs speed, not correctness). A heap someone else froze is left as it is."""
    global _frozen_by_runs
    if _frozen_by_runs or gc.get_freeze_count() == 0:
        gc.unfreeze()
        gc.freeze()
        _frozen_by_runs = True
    try:
        yield
    finally:
        if _frozen_by_runs:
            gc.unfreeze()
            _frozen_by_runs = False


class Run:
    """An iterator over a run's step records; ``end`` is set when it finishes.

    This is the one run loop: the core, the multi-robot system, the simulation, the supervisor
    and learning (an observer of the simulation's steps) all run through it.
    """

    def __init__(
        self,
        system: ProductionSystem,
        init: Posting,
        world: OutsideWorld,
        max_steps: int,
        *,
        step: Callable[[Posting], StepRecord] | None = None,
        resume: bool = False,
        cycle_window: int | None = None,
    ) -> None:
        self.system = system
        self.world = world
        self.max_steps = max_steps
        self.end: EndRecord | None = None
        self._init = init
        self._step = step or system.step
        self._resume = resume
        #: the cycle detector of this run (bounded memory, see :class:`CycleDetector`)
        self.detector = CycleDetector(cycle_window)
        self._iter = self._steps()

    def __iter__(self) -> Iterator[StepRecord]:
        return self._iter

    def __next__(self) -> StepRecord:
        return next(self._iter)

    def finish(self) -> EndRecord:
        """Run to the end, discarding records, and return how it ended."""
        for _ in self._iter:
            pass
        assert self.end is not None  # set by _steps before it returns
        return self.end

    def _first(self) -> tuple[StepRecord | None, int]:
        """The record of the first list (``None`` when resuming) and its step."""
        system, world = self.system, self.world
        if self._resume:
            return None, system.step_index
        first = world.post(0)
        init = self._init
        if len(first):
            init = _join(init, first, system.width)
        return system.reset(init), 0

    def _steps(self) -> Iterator[StepRecord]:
        with settled_heap():  # what is alive when the run starts is not traversed again by the collector
            yield from self._loop()

    def _loop(self) -> Iterator[StepRecord]:
        system, world = self.system, self.world
        record, t = self._first()
        seen = self.detector
        while True:
            if record is not None:
                world.read(record)
                yield record
                more = world.has_more(t)
                if record.empty and not more:
                    self.end = EndRecord("halt", t)
                    return
                if more:
                    seen.clear()
                elif record.drew_random:
                    seen.restart(system.state_key(), t)
                else:
                    found = seen.observe(system.state_key(), t)
                    if found is not None:
                        start, period = found
                        self.end = EndRecord("fixed_point" if period == 1 else "cycle", t, period, start)
                        return
            if t >= self.max_steps:
                self.end = EndRecord("max_steps", t)
                return
            t += 1
            record = self._step(world.post(t))


def _join(a: Posting, b: Posting, width: int) -> list[int]:
    return [*encode_messages(a, width), *encode_messages(b, width)]

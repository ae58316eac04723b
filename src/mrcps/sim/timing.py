"""Rates that are measured or said to be unmeasurable, never made up (``mrcps bench``, ``benchmarks/``).

A rate is units of work over the seconds they took. When those seconds are too few to be told
apart from the clock's noise (or, for a difference of two timings, from zero or less), dividing
gives an absurd figure (a run of 0 ns "runs" 10^13 steps/s). :func:`measure_rate` repeats the
work, larger each time, until its time reaches ``min_seconds``; if it never does within the tries
it returns a :class:`Rate` whose ``per_second`` is ``None`` and whose ``reason`` says why. JSON
carries such a figure as ``null``; text prints ``unmeasurable (reason)``.

Examples:
    >>> measure_rate(lambda work: work * 0.01, 10).per_second
    100.0
    >>> r = measure_rate(lambda work: 0.0, 10, tries=2)
    >>> r.per_second is None, r.work
    (True, 100)
    >>> r.reason
    '100 units took 0 ms, under the 20 ms a rate needs (2 tries, more work each)'
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["MIN_SECONDS", "Rate", "measure_rate", "rate_of", "ratio", "timed"]

#: the least time a rate is computed from (well above perf_counter's resolution and a scheduler tick)
MIN_SECONDS = 0.02


@dataclass(frozen=True)
class Rate:
    """``work`` units done in ``seconds``; ``per_second`` is ``None`` when that was unmeasurable."""

    per_second: float | None
    work: int
    seconds: float
    reason: str | None = None

    def rounded(self, digits: int = 1) -> float | None:
        """``per_second`` rounded, or ``None``."""
        return None if self.per_second is None else round(self.per_second, digits)

    @property
    def seconds_per_unit(self) -> float | None:
        """The time of one unit, or ``None`` when unmeasurable."""
        return None if self.per_second is None else 1.0 / self.per_second


def measure_rate(
    run: Callable[[int], float],
    work: int,
    *,
    min_seconds: float = MIN_SECONDS,
    tries: int = 3,
    growth: int = 10,
    max_work: int | None = None,
) -> Rate:
    """Units per second of ``run(work)``, which does ``work`` units and returns the seconds they took.

    While the seconds fall short of ``min_seconds`` the work grows (by the factor the shortfall
    suggests, at most ``growth``, at most to ``max_work``) and is run again, up to ``tries`` runs.

    Raises:
        ValueError: ``work`` < 1 or ``tries`` < 1.
    """
    if work < 1 or tries < 1:
        raise ValueError(f"measure_rate needs work >= 1 and tries >= 1, got work={work}, tries={tries}")
    seconds = 0.0
    for attempt in range(tries):
        seconds = run(work)
        if seconds >= min_seconds:
            return Rate(work / seconds, work, seconds)
        if attempt + 1 == tries or (max_work is not None and work >= max_work):
            break
        factor = growth if seconds <= 0 else min(growth, max(2, math.ceil(1.5 * min_seconds / seconds)))
        work = work * factor if max_work is None else min(max_work, work * factor)
    reason = f"{work:,} units took {max(seconds, 0.0) * 1e3:.3g} ms, under the {min_seconds * 1e3:g} ms a rate needs"
    if attempt > 0:
        reason += f" ({attempt + 1} tries, more work each)"
    return Rate(None, work, seconds, reason)


def rate_of(work: int, seconds: float, *, min_seconds: float = MIN_SECONDS) -> Rate:
    """The rate of ``work`` units done once in ``seconds``, where the work cannot be repeated larger
    (a run whose results are compared with another's): unmeasurable when ``seconds < min_seconds``.

    Examples:
        >>> rate_of(100, 0.5).per_second, rate_of(100, 1e-9).per_second
        (200.0, None)
    """
    return measure_rate(lambda _: seconds, max(1, work), min_seconds=min_seconds, tries=1)


def timed(fn: Callable[[int], object]) -> Callable[[int], float]:
    """``fn(work)`` as a function returning the wall-clock seconds it took (for :func:`measure_rate`)."""

    def run(work: int) -> float:
        start = time.perf_counter()
        fn(work)
        return time.perf_counter() - start

    return run


def ratio(a: float | None, b: float | None, digits: int = 2) -> float | None:
    """``a / b`` rounded, or ``None`` when either is unmeasurable (``None``) or ``b`` is not positive."""
    if a is None or b is None or b <= 0:
        return None
    return round(a / b, digits)

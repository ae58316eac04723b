"""Rate limits of the supervisor: token buckets for joins and signed refusals, and the refusal log.

A flood of frames (joins, forged posts) must cost the supervisor little and never fill its log:
:class:`Budget` drops events past a burst and a rate before they are queued or answered, and
:class:`RefusalLog` prints at most a few refusal lines a second, counting the rest.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import NamedTuple, TextIO

__all__ = ["LOG_LINES_PER_SECOND", "Budget", "RefusalLog"]

LOG_LINES_PER_SECOND = 10
"""Refusal lines the supervisor prints in one second of the monotonic clock; the rest are counted."""
LINE_LIMIT = 300
"""The most characters of a refusal line printed (a line never echoes a whole frame)."""


class _Level(NamedTuple):
    """One bucket: its tokens and when they were last counted (seconds)."""

    tokens: float
    when: float


class Budget:
    """Token buckets, one per id: each holds up to ``burst`` tokens and gains ``rate`` a second; an
    event spends one or is refused. The caller bounds the ids (robot ids, 0 for the rest).

    Args:
        burst: the tokens a bucket holds at most (and starts with).
        rate: the tokens a bucket gains a second.

    Examples:
        >>> b = Budget(burst=2, rate=1.0)
        >>> [b.take(1, 0.0), b.take(1, 0.0), b.take(1, 0.0), b.take(2, 0.0), b.take(1, 1.0)]
        [True, True, False, True, True]
    """

    def __init__(self, burst: float, rate: float) -> None:
        self.burst, self.rate = float(burst), float(rate)
        self._level: dict[int, _Level] = {}

    def take(self, key: int, now: float) -> bool:
        """Spend a token of ``key`` at time ``now`` (seconds), if it has one."""
        tokens, then = self._level.get(key, _Level(self.burst, now))
        tokens = min(self.burst, tokens + max(0.0, now - then) * self.rate)
        ok = tokens >= 1.0
        self._level[key] = _Level(tokens - 1.0 if ok else tokens, now)
        return ok

    def tokens(self, key: int) -> float:
        """The tokens ``key`` held when it was last counted (a full bucket if never)."""
        level = self._level.get(key)
        return self.burst if level is None else level.tokens


class RefusalLog:
    """The supervisor's event lines, and its refused frames counted and logged at a bounded rate.

    Args:
        out: where the lines go (flushed after each).
        lines_per_second: refusal lines printed in one second of ``clock`` at most.
        clock: seconds, monotonic.

    Examples:
        >>> import io
        >>> t = [0.0]
        >>> log = RefusalLog(io.StringIO(), lines_per_second=2, clock=lambda: t[0])
        >>> for _ in range(5):
        ...     log.refuse("refused a frame")
        >>> t[0] = 1.0
        >>> log.refuse("refused another")
        >>> print(log.out.getvalue(), end="")
        refused a frame
        refused a frame
        ... 3 more refusals not shown
        refused another
        >>> log.refused
        6
    """

    def __init__(
        self,
        out: TextIO,
        lines_per_second: int = LOG_LINES_PER_SECOND,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.out, self.lines_per_second, self._clock = out, lines_per_second, clock
        self._refused = 0
        self._window = 0  # the second of the clock the lines are counted in
        self._shown = 0  # refusal lines printed in it
        self._suppressed = 0  # refusal lines not printed in it

    @property
    def refused(self) -> int:
        """Frames refused so far (logged or not)."""
        return self._refused

    def say(self, text: str) -> None:
        """Print an event line (never rate-limited: joins, absences, returns)."""
        print(text, file=self.out, flush=True)

    def refuse(self, text: str) -> None:
        """Count a refused frame and log it, at most a few lines a second (the rest are counted)."""
        self._refused += 1
        now = int(self._clock())
        if now != self._window:
            if self._suppressed:
                self.say(f"... {self._suppressed} more refusals not shown")
            self._window, self._shown, self._suppressed = now, 0, 0
        if self._shown < self.lines_per_second:
            self._shown += 1
            self.say(text[:LINE_LIMIT])
        else:
            self._suppressed += 1

    def count(self) -> None:
        """Count a refused frame answered otherwise (its sender told why), without a line."""
        self._refused += 1

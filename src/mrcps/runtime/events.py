"""The supervisor's event queue: frames and liveliness changes from the transport's threads, bounded.

The transport calls its handlers on threads of its own; the supervisor handles every event on its
one thread, in arrival order. The queue bounds what can wait (events and bytes) and drops joins
past each key's rate before they are queued, so a flood costs the steps a few microseconds a frame.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from typing import Any, Literal, NamedTuple

from mrcps.limits import MAX_QUEUED_BYTES, MAX_QUEUED_EVENTS
from mrcps.runtime.ratelimit import Budget

__all__ = ["MAX_QUEUED_BYTES", "MAX_QUEUED_EVENTS", "Event", "EventQueue", "Kind"]


Kind = Literal["join", "post", "batch", "alive"]
"""What an event is: a robot's join or post, a worker's batched post, a liveliness change."""


class Event(NamedTuple):
    """One event: its kind, the key it arrived on and its payload (bytes; for ``alive``, a bool)."""

    kind: Kind
    key: str
    data: Any


class EventQueue:
    """Events waiting for the supervisor, within a count and a byte bound.

    Args:
        joins: the join budget, one bucket per source (a robot id; 0 for every other key).
        max_frame: the largest frame queued, in bytes.
        max_events: events waiting at most.
        max_bytes: bytes of frames waiting at most.
        clock: seconds, monotonic (the join budget's time).

    Examples:
        >>> q = EventQueue(Budget(burst=1, rate=0.0), max_frame=4)
        >>> q.put(Event("post", "k", b"abc")); q.put(Event("post", "k", b"abcdef"))
        >>> q.put(Event("join", "k", b"a"), source=1); q.put(Event("join", "k", b"b"), source=1)
        >>> q.qsize(), q.queued_bytes, q.dropped
        (2, 4, 2)
        >>> q.get(0).data, q.get(0).data, q.get(0), q.queued_bytes
        (b'abc', b'a', None, 0)
    """

    def __init__(
        self,
        joins: Budget,
        max_frame: int,
        max_events: int = MAX_QUEUED_EVENTS,
        max_bytes: int = MAX_QUEUED_BYTES,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._joins, self.max_frame, self.max_bytes, self._clock = joins, max_frame, max_bytes, clock
        self._queue: queue.Queue[Event] = queue.Queue(max_events)
        self._lock = threading.Lock()
        self._bytes = 0
        self._dropped = 0

    @property
    def queued_bytes(self) -> int:
        """Bytes of the frames waiting."""
        return self._bytes

    @property
    def dropped(self) -> int:
        """Events dropped so far: past a bound, or joins past their key's rate."""
        return self._dropped

    def put(self, event: Event, source: int | None = None) -> None:
        """Queue an event from a transport thread, within the bounds (else drop it, counted).

        Args:
            event: the event.
            source: for a join, the bucket of the join budget it spends a token of.
        """
        size = len(event.data) if isinstance(event.data, bytes | bytearray) else 0
        with self._lock:
            if source is not None and not self._joins.take(source, self._clock()):
                self._dropped += 1  # over its key's join rate: never queued
                return
            if size > self.max_frame or self._bytes + size > self.max_bytes:
                self._dropped += 1
                return
            self._bytes += size
        try:
            self._queue.put_nowait(event)
        except queue.Full:
            with self._lock:
                self._bytes -= size
                self._dropped += 1

    def get(self, timeout: float) -> Event | None:
        """The next event, waiting at most ``timeout`` seconds (``None`` if none came)."""
        try:
            event = self._queue.get(timeout=max(0.0, timeout))
        except queue.Empty:
            return None
        if isinstance(event.data, bytes | bytearray):
            with self._lock:
                self._bytes -= len(event.data)
        return event

    def empty(self) -> bool:
        """Whether no event waits."""
        return self._queue.empty()

    def qsize(self) -> int:
        """Events waiting (approximately, as :meth:`queue.Queue.qsize`)."""
        return self._queue.qsize()

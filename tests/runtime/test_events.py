"""The supervisor's event queue alone: bounded in events and bytes, joins within their key's rate."""

from __future__ import annotations

import threading

from mrcps.runtime.events import Event, EventQueue
from mrcps.runtime.ratelimit import Budget


def _queue(max_frame: int = 100, max_events: int = 100, max_bytes: int = 1000) -> EventQueue:
    return EventQueue(Budget(burst=2, rate=0.0), max_frame, max_events, max_bytes)


def test_events_come_out_in_the_order_they_went_in() -> None:
    q = _queue()
    events = [Event("post", f"k{i}", bytes([i])) for i in range(5)] + [Event("alive", "a", False)]
    for e in events:
        q.put(e)
    assert [q.get(0) for _ in events] == events and q.get(0) is None and q.empty()


def test_a_frame_over_the_frame_limit_is_dropped_and_counted() -> None:
    q = _queue(max_frame=4)
    q.put(Event("post", "k", b"12345"))
    q.put(Event("post", "k", b"1234"))
    assert q.qsize() == 1 and q.dropped == 1 and q.queued_bytes == 4


def test_the_bytes_waiting_are_bounded_and_given_back_when_handled() -> None:
    q = _queue(max_bytes=10)
    for _ in range(4):
        q.put(Event("post", "k", b"xxxx"))
    assert q.qsize() == 2 and q.dropped == 2 and q.queued_bytes == 8
    q.get(0)
    assert q.queued_bytes == 4
    q.put(Event("post", "k", b"xxxx"))
    assert q.qsize() == 2 and q.dropped == 2


def test_the_events_waiting_are_bounded() -> None:
    q = _queue(max_events=3)
    for _ in range(5):
        q.put(Event("post", "k", b"x"))
    assert q.qsize() == 3 and q.dropped == 2 and q.queued_bytes == 3  # a dropped event's bytes are given back


def test_joins_past_their_sources_budget_are_dropped_before_they_are_queued() -> None:
    q = _queue()
    for source in (1, 1, 1, 2, 0, 0, 0):
        q.put(Event("join", "k", b"j"), source=source)
    assert q.qsize() == 5 and q.dropped == 2
    q.put(Event("post", "k", b"p"))  # a post spends no join token
    assert q.qsize() == 6


def test_waiting_for_an_event_ends_at_the_timeout_or_when_one_comes() -> None:
    q = _queue()
    assert q.get(0.01) is None
    threading.Timer(0.05, lambda: q.put(Event("alive", "a", True))).start()
    assert q.get(5.0) == Event("alive", "a", True)

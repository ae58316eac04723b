"""The supervisor's rate limits alone: token buckets, and the refusal log's lines a second."""

from __future__ import annotations

import io

from mrcps.runtime.ratelimit import LOG_LINES_PER_SECOND, Budget, RefusalLog


def test_a_bucket_spends_its_burst_then_refills_at_its_rate() -> None:
    b = Budget(burst=3, rate=2.0)
    assert [b.take(7, 10.0) for _ in range(4)] == [True, True, True, False]
    assert b.take(7, 10.25) is False  # half a token
    assert b.take(7, 10.5) is True  # one token a half second
    assert b.take(7, 1000.0) and b.tokens(7) == 2.0  # refilled to the burst, never past it


def test_each_id_has_a_bucket_of_its_own() -> None:
    b = Budget(burst=1, rate=0.0)
    assert b.take(1, 0.0) and not b.take(1, 5.0)
    assert b.take(2, 5.0) and b.take(0, 5.0)
    assert b.tokens(3) == 1.0  # never counted: full


def test_a_clock_going_back_adds_no_tokens() -> None:
    b = Budget(burst=2, rate=1.0)
    assert b.take(1, 10.0) and b.take(1, 10.0)
    assert not b.take(1, 5.0)


def _log() -> tuple[RefusalLog, io.StringIO, list[float]]:
    out, now = io.StringIO(), [100.0]
    return RefusalLog(out, clock=lambda: now[0]), out, now


def test_refusals_past_the_lines_a_second_are_counted_and_said_once_the_second_is_over() -> None:
    log, out, now = _log()
    for i in range(25):
        log.refuse(f"refused frame {i}")
    assert out.getvalue().splitlines() == [f"refused frame {i}" for i in range(LOG_LINES_PER_SECOND)]
    now[0] = 101.5
    log.refuse("refused a later frame")
    lines = out.getvalue().splitlines()
    assert lines[LOG_LINES_PER_SECOND:] == ["... 15 more refusals not shown", "refused a later frame"]
    assert log.refused == 26


def test_a_refusal_line_is_cut_to_300_characters() -> None:
    log, out, _ = _log()
    log.refuse("x" * 5000)
    assert out.getvalue() == "x" * 300 + "\n"


def test_event_lines_are_never_limited_and_count_no_refusal() -> None:
    log, out, _ = _log()
    for _ in range(3 * LOG_LINES_PER_SECOND):
        log.say("robot 1 joined")
    assert len(out.getvalue().splitlines()) == 3 * LOG_LINES_PER_SECOND and log.refused == 0


def test_a_refusal_answered_otherwise_is_counted_without_a_line() -> None:
    log, out, _ = _log()
    log.count()
    assert log.refused == 1 and out.getvalue() == ""

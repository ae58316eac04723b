"""The supervisor's lock table: mutual exclusion, all-or-nothing, FIFO without overtaking, release."""

from __future__ import annotations

import numpy as np
import pytest

from mrcps.errors import ConfigError
from mrcps.mrc.tags import TagLayout
from mrcps.sim.locks import GRANT, HOLD, MOTION, NEED, REQUEST, LockManager, SupervisorCodec, needed_payload


def test_take_and_mutual_exclusion() -> None:
    lm = LockManager(4)
    lm.take(1, [0])
    with pytest.raises(ValueError, match="already held by robot 1"):
        lm.take(2, [0])
    assert lm.held(1) == {0} and lm.held(2) == frozenset()


def test_all_or_nothing_and_fifo_with_reservation() -> None:
    lm = LockManager(4)
    lm.take(1, [0])
    lm.request(2, [0, 1], step=1)  # wants 0 (held) and 1 (free): nothing granted
    lm.request(3, [1], step=2)  # younger, wants 1: must not overtake robot 2
    assert lm.grant(2) == []
    assert lm.held(2) == frozenset() and lm.held(3) == frozenset()
    lm.release_unoccupied(1, frozenset(), step=100)  # robot 1 leaves quadrant 0
    lm.request(2, [0, 1], step=100)
    lm.request(3, [1], step=100)
    assert lm.grant(100) == [(2, frozenset({0, 1}))]
    assert lm.pending[0].robot == 3


def test_requests_expire_unless_renewed_and_keep_their_place() -> None:
    lm = LockManager(2)
    lm.take(1, [0])
    lm.request(2, [0], step=1)
    lm.request(3, [0], step=2)
    lm.request(2, [0], step=3)  # renewed: still first in line
    lm.expire(3)
    assert [r.robot for r in lm.pending] == [2]
    lm.request(3, [0], step=4)
    lm.request(2, [0], step=4)
    assert [r.robot for r in sorted(lm.pending, key=lambda r: r.since)] == [2, 3]


def test_release_after_grace_or_on_leaving() -> None:
    lm = LockManager(4, grace=3)
    lm.request(1, [2], step=10)
    assert lm.grant(10) == [(1, frozenset({2}))]
    assert lm.release_unoccupied(1, frozenset(), step=12) == []  # not entered yet: kept during the grace
    lm.entered(1, frozenset({2}))
    assert lm.release_unoccupied(1, frozenset(), step=12) == [2]  # entered and left: released at once
    lm.request(1, [3], step=20)
    lm.grant(20)
    assert lm.release_unoccupied(1, frozenset(), step=23) == [3]  # never entered: released after the grace


def test_a_held_quadrant_is_not_requested() -> None:
    lm = LockManager(2)
    lm.take(1, [0])
    lm.request(1, [0], step=1)
    assert lm.pending == []


def test_supervisor_messages_are_the_tag_layouts_addressed_messages() -> None:
    layout = TagLayout(robots=5, payload=needed_payload(16, 5))
    codec = SupervisorCodec(layout, 16)
    got = codec.encode(np.array([3, 5, 1]), np.array([NEED, GRANT, MOTION]), np.array([7, 15, 0])).tolist()
    want = [layout.addressed(0, 3, codec.content(NEED, 7)), layout.addressed(0, 5, codec.content(GRANT, 15))]
    want.append(layout.addressed(0, 1, codec.content(MOTION, 0)))
    assert got == [int(m, 2) for m in want]
    assert layout.decode(want[0]).kind == "global" and layout.decode(want[0]).addressee == 3


def test_requests_are_decoded_from_robots_posted_global_messages() -> None:
    layout = TagLayout(robots=5, payload=needed_payload(16, 5))
    codec = SupervisorCodec(layout, 16)
    request = [layout.addressed(j, 0, codec.content(REQUEST, q)) for j, q in [(2, 9), (4, 0)]]
    noise = [
        layout.addressed(2, 3, codec.content(REQUEST, 1)),  # addressed to a robot, not the supervisor
        layout.addressed(2, 0, codec.content(NEED, 1)),  # another content type
        layout.addressed(0, 2, codec.content(HOLD, 1)),  # the supervisor's own message
    ]
    senders, quadrants = codec.requests([int(m, 2) for m in request + noise])
    assert list(zip(senders.tolist(), quadrants.tolist(), strict=True)) == [(2, 9), (4, 0)]


def test_only_the_lock_protocols_messages_are_protected() -> None:
    layout = TagLayout(robots=4, payload=needed_payload(16, 4))
    codec = SupervisorCodec(layout, 16)
    patterns = codec.protected()

    def protected(message: str) -> bool:
        return any(all(p in ("*", m) for p, m in zip(pat, message, strict=True)) for pat in patterns)

    assert protected(layout.addressed(0, 2, codec.content(NEED, 3)))
    assert protected(layout.addressed(0, 2, codec.content(GRANT, 3)))
    assert protected(layout.addressed(0, 2, codec.content(HOLD, 3)))
    assert protected(layout.addressed(3, 0, codec.content(REQUEST, 3)))
    assert not protected(layout.addressed(0, 2, codec.content(MOTION, 3)))  # the motion detector's report
    assert not protected(layout.addressed(3, 0, codec.content(NEED, 3)))  # a robot's other global posting
    assert not protected(layout.addressed(3, 1, codec.content(REQUEST, 3)))  # addressed to a robot


def test_a_payload_too_narrow_for_supervisor_messages_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="payload"):
        SupervisorCodec(TagLayout(robots=4, payload=5), 16)


def test_settle_releases_what_no_robot_is_in_after_entering_or_the_grace() -> None:
    lm = LockManager(4, grace=3)
    lm.take(1, [0, 1])
    lm.take(2, [2])
    lm.request(2, [3], step=5)
    lm.grant(5)
    cells = np.array([[0, 1], [2, 3]])
    lm.settle(cells, np.array([[True, False], [True, False]]), step=6)  # robot 1 left 1; robot 2 not yet in 3
    assert lm.held(1) == {0} and lm.held(2) == {2, 3}
    lm.settle(cells, np.array([[True, False], [True, False]]), step=8)
    assert lm.held(2) == {2}  # the grace ran out
    assert lm.holders() == {0: 1, 2: 2}

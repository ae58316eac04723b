"""The supervisor's lock table: mutual exclusion, all-or-nothing, FIFO without overtaking, release."""

from __future__ import annotations

import pytest

from mrcps.sim.locks import LockManager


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

"""The candidate rules are one rule set (a batch's flags and a section's first reason agree with
a rule-by-rule reference), and a step's postings merge into the engine's candidates the same
whether they came as tuples or as a batched post's structured array."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrcps.mrc.tags import TagLayout
from mrcps.runtime.frames import bad_candidates, candidate_array, candidate_faults, validate_candidates
from mrcps.runtime.postings import RobotPosting, merge_postings
from mrcps.runtime.protocol import FrameError
from mrcps.selection import Candidate

LAYOUT = TagLayout(3, 4)  # 2 + 2 + 4 = 8 bits
WIDE = TagLayout(3, 70)  # two words a message

candidate = st.tuples(
    st.integers(0, 2**9 - 1),  # one bit too wide now and then
    st.sampled_from([0, 5, -(2**62), 2**62]),
    st.sampled_from([1.0, math.inf, math.nan]),
    st.integers(0, 4),  # the order's robot bits: 0..4
)


def reference(c: tuple[int, int, float, int], robot: int, layout: TagLayout) -> str | None:
    """The rules one by one, in order: the message of the first one broken."""
    message, priority, strength, order = c
    if message >> layout.width:
        return f"a candidate is not a {layout.width}-bit message"
    why = layout.refusal("robot", robot, message)
    if why is not None:
        return why
    if not math.isfinite(strength):
        return f"robot {robot}: a candidate's strength must be a finite number"
    if not -(2**62) <= priority < 2**62:
        return f"robot {robot}: a candidate's priority must be an integer in [-2**62, 2**62)"
    if order != robot - 1:
        return f"robot {robot}: a candidate's order is not one of its productions"
    return None


def as_array(cands: list[tuple[int, int, float, int]], width: int) -> np.ndarray:
    return candidate_array([Candidate(m, p, s, o << 32 | 7) for m, p, s, o in cands], width)


@settings(max_examples=150, deadline=None)
@given(cands=st.lists(candidate, max_size=6), robot=st.integers(1, 3), wide=st.booleans())
def test_a_section_raises_the_first_broken_rule_and_a_batch_flags_exactly_the_broken(cands, robot, wide) -> None:  # type: ignore[no-untyped-def]
    layout = WIDE if wide else LAYOUT
    if wide:  # the same candidates in the two-word layout: shift the tags up past the wider payload
        cands = [(m >> 4 << 70 | m & 15, p, s, o) for m, p, s, o in cands]
    arr = as_array(cands, layout.width)
    reasons = [reference(c, robot, layout) for c in cands]
    flagged = bad_candidates(arr, np.full(len(cands), robot), layout).tolist()
    assert flagged == [r is not None for r in reasons]
    rule_first = [r for rule in range(5) for r in reasons if r is not None and _rule(r) == rule][:1]
    if rule_first:
        with pytest.raises(FrameError) as err:
            validate_candidates(arr, robot, layout)
        assert str(err.value) == rule_first[0]
    else:
        validate_candidates(arr, robot, layout)


def _rule(message: str) -> int:
    for n, part in enumerate(["-bit message", "may not post", "strength", "priority", "order"]):
        if part in message:
            return n
    raise AssertionError(message)


def test_an_unknown_robot_is_refused_for_its_section_and_flagged_in_a_batch() -> None:
    arr = as_array([(0b01000001, 0, 1.0, 3)], LAYOUT.width)
    with pytest.raises(FrameError, match=r"unknown robot id 4 \(the system has 1..3\)"):
        validate_candidates(arr, 4, LAYOUT)
    assert bad_candidates(arr, np.array([4]), LAYOUT).tolist() == [True]
    assert candidate_faults(arr, 4, LAYOUT).tolist() == [1]


@settings(max_examples=60, deadline=None)
@given(
    posts=st.lists(
        st.one_of(st.none(), st.lists(st.tuples(st.integers(0, 255), st.integers(-3, 3), st.integers(0, 9)))),
        min_size=1,
        max_size=4,
    )
)
def test_postings_merge_the_same_as_tuples_or_as_arrays(posts) -> None:  # type: ignore[no-untyped-def]
    tuples = [
        None if p is None else RobotPosting(tuple(Candidate(m, pr, 1.0, o) for m, pr, o in p), ("x",)) for p in posts
    ]
    arrays = [None if p is None else RobotPosting(candidate_array(list(p.candidates), 8), p.fired) for p in tuples]
    got = [merge_postings(ps, 8) for ps in (tuples, arrays)]
    assert list(got[0][0]) == list(got[1][0])
    assert got[0][1] == got[1][1] == [None if p is None else ("x",) for p in posts]
    want = [Candidate(m, pr, 1.0, j << 32 | o, j) for j, p in enumerate(posts) if p for m, pr, o in p]
    assert list(got[0][0]) == want
    wide = merge_postings(tuples, 70)[0]  # more than 64 bits: tuples, the same
    assert wide == want

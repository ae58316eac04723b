"""Merging posts held as columns (a worker's batched post) equals merging candidate tuples, and
both equal the in-process step: same list, same drops, same commands, under every policy
(:func:`mrcps.runtime.postings.merge_postings`, then :meth:`MRCSystem.step_with`)."""

from __future__ import annotations

from conftest import CLYDE
from hypothesis import given, settings
from hypothesis import strategies as st

from mrcps.mrc.program import load_program
from mrcps.mrc.records import MRCStepRecord
from mrcps.mrc.system import MRCSystem, RobotSpec
from mrcps.runtime.frames import candidate_array
from mrcps.runtime.postings import RobotPosting, merge_postings
from mrcps.selection import candidates
from mrcps.system import ListMade

CLYDE_PROG = load_program(CLYDE)


def fleet(n: int, **kw: object) -> MRCSystem:
    return MRCSystem([RobotSpec(f"r{j}", CLYDE_PROG) for j in range(1, n + 1)], payload=3, **kw)  # type: ignore[arg-type]


def step_with(mrc: MRCSystem, feed: list[str], posts: list[RobotPosting | None], **kw: object) -> MRCStepRecord:
    """A step from robot processors' posts, as the supervisor makes it."""
    cands, fired = merge_postings(posts, mrc.width)
    return mrc.step_with(feed, cands, fired, **kw)  # type: ignore[arg-type]


def postings(mrc: MRCSystem, as_arrays: bool) -> list[RobotPosting | None]:
    """What each robot's processor would post on the current list (the in-process system's own match)."""
    sat = mrc.satisfied_now()
    per: list[list] = [[] for _ in mrc.specs]
    for c in candidates(mrc.producers, sat, mrc.policy, strengths=mrc.strengths, by_group=True):
        per[c.group].append(c)
    fired: list[list[str]] = [[] for _ in mrc.specs]
    for i in sat:
        fired[mrc.robot_of(i)[0] - 1].append(mrc.labels[i])
    out: list[RobotPosting | None] = []
    for j, cands in enumerate(per):
        body = candidate_array(cands, mrc.width) if as_arrays else tuple(cands)
        out.append(RobotPosting(body, tuple(fired[j])))
    return out


@settings(max_examples=40, deadline=None)
@given(
    robots=st.integers(1, 6),
    capacity=st.integers(1, 12),
    policy=st.sampled_from(["priority", "strength", "random", "bid"]),
    fairness=st.booleans(),
    seed=st.integers(0, 2**16),
    sightings=st.lists(st.tuples(st.integers(1, 6), st.sampled_from(["000", "001", "010", "011", "100", "110"]))),
)
def test_columns_merge_as_tuples_and_as_the_in_process_step(
    robots: int, capacity: int, policy: str, fairness: bool, seed: int, sightings: list[tuple[int, str]]
) -> None:
    systems = [fleet(robots, capacity=capacity, policy=policy, seed=seed, fairness=fairness) for _ in range(3)]
    layout = systems[0].layout
    init = sorted({layout.encode(min(k, robots), "external", f) for k, f in sightings})
    for mrc in systems:
        mrc.reset(init)
    for _ in range(6):
        feed = [layout.encode(1, "external", "011")]
        posted = [postings(systems[1], as_arrays=False), postings(systems[2], as_arrays=True)]
        want = systems[0].step(feed)
        got = [step_with(systems[1], feed, posted[0]), step_with(systems[2], feed, posted[1])]
        for rec in got:
            assert rec.messages == want.messages
            assert rec.dropped == want.dropped
            assert sorted(rec.satisfied) == sorted(want.satisfied)
            assert {j: r.commands for j, r in rec.acted.items()} == {j: r.commands for j, r in want.acted.items()}
        draws = [s.rng.random() for s in systems]  # the same random numbers were drawn in all three
        assert draws[0] == draws[1] == draws[2]


def test_an_absent_robot_posts_nothing_in_either_form() -> None:
    a, b = fleet(3), fleet(3)
    for mrc in (a, b):
        mrc.reset([mrc.layout.encode(2, "external", "011"), mrc.layout.encode(3, "external", "010")])
    pa, pb = postings(a, False), postings(b, True)
    pa[1] = pb[1] = None
    ra, rb = step_with(a, [], pa), step_with(b, [], pb)
    assert ra.messages == rb.messages and not any(b.layout.decode(m).robot == 2 for m in rb.messages)


def test_made_sees_the_new_list_before_its_commands_are_interpreted() -> None:
    """``step_with(made=...)`` hands over the list once it is made (a :class:`ListMade`, not a record):
    its messages are the step's, the system already holds them, and no robot has acted on them yet."""
    mrc = fleet(3)
    mrc.reset([mrc.layout.encode(k, "external", "011") for k in (1, 2, 3)])  # every robot sees a rat
    step_with(mrc, [], postings(mrc, True))  # its sightings become control messages on the next list
    seen: list[tuple[list[int], list[list[int]], list[object]]] = []

    def made(new: ListMade) -> None:
        seen.append((list(new.values()), mrc.list_rows().tolist(), [r.state for r in mrc.robots]))

    before = [r.state for r in mrc.robots]
    rec = step_with(mrc, [], postings(mrc, True), made=made)
    assert len(seen) == 1
    values, rows, states = seen[0]
    assert values == rec.values and rows == [[v] for v in rec.values] and states == before
    assert rec.acted and [r.state for r in mrc.robots] != before  # the commands ran after
    step_with(mrc, [], postings(mrc, True))  # and the hook is for that one step only
    assert len(seen) == 1


def test_every_robot_absent_in_one_step_gives_the_outside_worlds_list() -> None:
    """Issue 21: with every posting ``None`` (all robots absent) the step is the outside world's
    messages alone, not a crash, and the next step with posts goes on as before."""
    mrc, ref = fleet(2), fleet(2)
    for system in (mrc, ref):
        system.reset([system.layout.encode(1, "external", "011")])
    feed = [mrc.layout.encode(2, "external", "010")]
    rec = step_with(mrc, feed, [None, None])
    assert rec.messages == step_with(ref, feed, [RobotPosting((), ()), RobotPosting((), ())]).messages
    assert [mrc.layout.decode(m).robot for m in rec.messages] == [2]
    assert step_with(mrc, [], postings(mrc, True)).messages == step_with(ref, [], postings(ref, True)).messages

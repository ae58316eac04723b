"""The supervisor's lock table: mutual exclusion, all-or-nothing, FIFO without overtaking, release."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mrcps.bits import mask_value
from mrcps.errors import ConfigError
from mrcps.mrc.commands import Command, RobotCommand
from mrcps.mrc.tags import TagLayout
from mrcps.sim.locks import (
    GRANT,
    LEFT,
    MOTION,
    NEED,
    REQUEST,
    UNLOCK,
    LockManager,
    SupervisorCodec,
    lock_productions,
    needed_payload,
)
from mrcps.sim.scenario import load_scenario
from mrcps.sim.simulation import Simulation
from mrcps.sim.world import WorldConfig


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
        layout.addressed(0, 2, codec.content(LEFT, 1)),  # the supervisor's own message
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
    assert protected(layout.addressed(0, 2, codec.content(LEFT, 3)))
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


# --- the protocol on the list: fleet runs ---------------------------------------------------


def _fleet(seed: int, mode: str = "occupancy") -> Simulation:
    sc = load_scenario("fleet")
    sc = dataclasses.replace(sc, world=dataclasses.replace(sc.world, lock_mode=mode))
    return Simulation(sc, seed=seed)


def _lock_messages(sim: Simulation, values: list[int]) -> dict[str, set[tuple[int, int]]]:
    """``request``/``unlock``/``grant`` → {(robot, quadrant)}: the robots' Lock and Unlock, the supervisor's GRANT."""
    codec = sim.codec
    out: dict[str, set[tuple[int, int]]] = {}
    for name, kind in (("request", REQUEST), ("unlock", UNLOCK)):
        s, q = codec.requests(values, kind)
        out[name] = set(zip(s.tolist(), q.tolist(), strict=True))
    mask, value = mask_value(codec.pattern(GRANT))
    c = sim.layout.content_bits
    out["grant"] = {
        (v >> c & ((1 << sim.layout.primary_bits) - 1), v >> codec.q_shift & ((1 << codec.qbits) - 1))
        for v in values
        if v & mask == value
    }
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_change_of_holder_is_a_lock_or_unlock_on_the_list(seed: int) -> None:
    sim = _fleet(seed)
    assert sim.locks is not None
    before = sim.locks.holder.copy()
    granted: set[tuple[int, int]] = set()
    for rec in sim.run(1000):
        seen = _lock_messages(sim, rec.values)
        assert granted <= seen["grant"]  # last step's grants are on this list
        after = sim.locks.holder
        granted = set()
        for q in np.flatnonzero(after != before).tolist():
            old, new = int(before[q]), int(after[q])
            if old:
                assert (old, q) in seen["unlock"]  # released only on its holder's Unlock
            if new:
                assert (new, q) in seen["request"]  # granted only on a Lock request
                granted.add((new, q))
        before = after.copy()
        for body in sim.bodies:  # the invariant: every disc inside quadrants its robot holds
            assert sim.cfg.quadrants_overlapped(body.x, body.y, body.radius) <= sim.locks.held(body.index)
    m = sim.metrics_json()
    assert m["robot_collisions"] == 0 and m["lock_grants"] > 0


def test_the_productions_coordinate_the_fleet_and_the_interlock_is_rarely_needed() -> None:
    runs = [_fleet(seed) for seed in range(4)]
    for sim in runs:
        for _ in sim.run(1000):
            pass
    totals = [sim.metrics_json() for sim in runs]
    assert all(t["robot_collisions"] == 0 for t in totals)
    assert sum(t["lock_grants"] for t in totals) > 100
    # the world's interlock stops or refuses a robot on well under 1% of robot-steps (README: 20 seeds)
    assert sum(t["interlock_refusals"] for t in totals) < 0.01 * 4 * 4 * 1000


@pytest.mark.parametrize("seed", [0, 1])
def test_motion_mode_lets_only_one_moving_robot_into_a_quadrant(seed: int) -> None:
    sim = _fleet(seed, "motion")
    assert sim.locks is not None
    for _ in sim.run(600):
        moving = [j for j, r in enumerate(sim.mrc.robots, 1) if r.state.motion is not None]
        seen: dict[int, int] = {}
        for j in moving:
            body = sim.bodies[j - 1]
            occupied = sim.cfg.quadrants_overlapped(body.x, body.y, body.radius)
            assert occupied <= sim.locks.held(j)  # a moving robot holds every quadrant it is in
            for q in occupied:
                assert seen.setdefault(q, j) == j  # so no two moving robots share a quadrant
    assert sim.metrics_json()["lock_grants"] > 0


def test_a_fixed_seed_gives_the_same_lock_trace() -> None:
    def trace(sim: Simulation) -> list[tuple[list[int], list[int]]]:
        assert sim.locks is not None
        return [(rec.values, sim.locks.holder.tolist()) for rec in sim.run(300)]

    assert trace(_fleet(3)) == trace(_fleet(3))


def test_an_unlock_of_a_quadrant_the_disc_is_in_is_ignored_in_occupancy_mode() -> None:
    sim = _fleet(0)
    assert sim.locks is not None
    held = sorted(sim.locks.held(1))
    sim.lock_supervisor.unlock(np.array([1] * len(held)), np.array(held), sim.lock_supervisor.claims())
    assert sorted(sim.locks.held(1)) == held
    assert not sim.locks.unlock(2, held[0])  # nor can another robot unlock it


def test_an_unlock_of_a_quadrant_the_course_claims_again_is_ignored() -> None:
    sim = _fleet(0)
    assert sim.locks is not None
    robot, cells, valid, k = sim.lock_supervisor.claims()
    ahead = {int(q) for q in cells[0, k:][valid[0, k:]]} - {int(q) for q in cells[0, :k][valid[0, :k]]}
    free = [q for q in sorted(ahead) if sim.locks.holder[q] == 0]
    assert free, "robot 1's look-ahead reaches a free quadrant at the start"
    q = free[0]
    sim.locks.holder[q] = 1  # as if granted
    sim.lock_supervisor.unlock(np.array([1]), np.array([q]), (robot, cells, valid, k))
    assert sim.locks.holder[q] == 1  # still ahead of it: kept
    sim.lock_supervisor.unlock(np.array([1]), np.array([q]), (robot, cells, np.zeros_like(valid), k))
    assert sim.locks.holder[q] == 0  # no longer claimed: released


def test_the_supervisor_claims_the_course_a_pending_turn_sets() -> None:
    """Robot 1's camera reports a close elephant: its productions post TURN for the next list, and
    the supervisor, reading that post, claims the fan around the reversed course now."""
    sim = _fleet(0)
    mrc = sim.mrc
    turn_close = next(p for p in mrc.productions if p.label == "bot1.turn_close_elephant")
    close_elephant = int(str(turn_close.conditions[0]).replace("*", "0"), 2)
    mrc.reset([close_elephant])
    assert mrc.commands_in(mrc.posts_of(mrc.satisfied_now())) == {1: (RobotCommand(Command.TURN),)}
    heading = mrc.robots[0].state.heading
    first = sim.lock_supervisor.turned_courses()[0]
    assert first[0].tolist() == [1]
    assert first[1].tolist() == [pytest.approx((heading + 180.0) % 360.0)]
    valid = sim.lock_supervisor.claims()[2]
    plain_valid = sim.lock_supervisor.fan(np.fromiter((r.state.course for r in mrc.robots), np.float64, sim.n))[1]
    assert valid[0].sum() > plain_valid[0].sum()  # robot 1 claims more: the fan behind it


def test_fleet_runs_with_no_collision_and_no_interlock_refusal() -> None:
    """The lock productions alone coordinate the fleet: the world's safety interlock is never used
    (these seeds each used it 1-15 times before the supervisor read the robots' pending turns)."""
    for seed in (0, 1, 3):
        sim = _fleet(seed)
        for _ in sim.run():
            pass
        totals = sim.metrics_json()
        assert totals["robot_collisions"] == 0, seed
        assert totals["interlock_refusals"] == 0, seed
        assert totals["rats_caught"] > 0, seed


def test_lock_mode_must_be_occupancy_or_motion() -> None:
    with pytest.raises(ConfigError, match="lock_mode"):
        WorldConfig(lock_mode="quadrant").check()


def test_lock_productions_cover_every_quadrant() -> None:
    text = lock_productions(16)
    assert text.count("/ @self>0:11_") == 16 and text.count("/ @self>0:10_") == 16
    assert "halt_on_need: @0>self:01_**** / 10000" in text


@pytest.mark.parametrize(("robots", "payload", "quadrants"), [(3, 8, 4), (12, 10, 9), (40, 60, 16)])
def test_the_supervisor_codec_decodes_what_it_encodes_and_a_robots_request(
    robots: int, payload: int, quadrants: int
) -> None:
    codec = SupervisorCodec(TagLayout(robots, payload), quadrants)
    rng = np.random.default_rng(robots)
    to, kind, q = rng.integers(0, robots + 1, 50), rng.integers(0, 4, 50), rng.integers(0, quadrants, 50)
    got = codec.decode(codec.encode(to, kind, q))
    assert [a.tolist() for a in got] == [to.tolist(), kind.tolist(), q.tolist()]
    content = (REQUEST << codec.type_shift) | (quadrants - 1) << codec.q_shift
    request = codec.layout.encode_addressed_many(2, 0, content)  # robot 2 asks the supervisor for the last quadrant
    assert [a.tolist() for a in codec.decode(request)] == [0, REQUEST, quadrants - 1]
    assert [a.tolist() for a in codec.requests([int(request)])] == [[2], [quadrants - 1]]

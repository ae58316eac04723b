"""The engine's public seams (mrcps.system module docstring, "Extending the engine"): a list made
before its record, the over-capacity ``choose``, the grouping arrays, the current list as rows,
and candidates matched elsewhere; every matcher gives the same."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import bits, systems
from hypothesis import given, settings
from hypothesis import strategies as st

from mrcps import ConfigError, ProductionSystem, WidthError, parse_rules
from mrcps.mrc.program import parse_program
from mrcps.mrc.system import MRCSystem, RobotSpec
from mrcps.selection import Candidate, Selection
from mrcps.system import ListMade

MATCHERS = ["reference", "hash", "numpy", "numba"]


@settings(max_examples=30, deadline=None)
@given(systems(max_width=70), st.data())
def test_a_list_made_first_gives_the_record_that_step_gives(case, data) -> None:  # type: ignore[no-untyped-def]
    ps, messages = case
    external = data.draw(st.lists(bits(ps.width), max_size=3))
    for matcher in MATCHERS:
        a, b = ProductionSystem(ps, capacity=3, matcher=matcher), ProductionSystem(ps, capacity=3, matcher=matcher)
        want = [a.reset(messages).to_json(), a.step(external).to_json()]
        made = [b.start(messages), b.advance(external)]
        assert isinstance(made[1], ListMade) and made[1].step == 1 and made[1].matched and not made[0].matched
        assert b.list_rows().tolist() == made[1].rows().tolist()
        if ps.width <= 64:
            assert b.list_rows().tolist() == [[v] for v in made[1].values()]
        assert [b.record_of(m).to_json() for m in made] == want
        assert b.state_key() == a.state_key()


def test_encoded_postings_are_checked_once_and_taken_as_they_are() -> None:
    system = ProductionSystem(parse_rules("00011 / 10000\n"))
    ext = system.encode(["00011", "00011"])
    assert system.record_of(system.start(ext)).messages == ["00011"]
    with pytest.raises(WidthError):
        system.encode(["0001"])  # a message of the wrong width, refused before anything changes
    assert system.messages.values == (3,)


def test_choose_decides_only_when_the_list_overflows() -> None:
    calls: list[tuple[list[int], list[int]]] = []

    def largest(external: list[int], cands: list[Candidate]) -> Selection:
        calls.append((external, [c.message for c in cands]))
        every = sorted({*external, *(c.message for c in cands)}, reverse=True)
        return Selection(every[:2], every[2:], False)

    ps = parse_rules("00001 / 10000\n00001 / 10001\n00001 / 10010\n")
    system = ProductionSystem(ps, capacity=3, choose=largest)
    system.reset(["00001"])
    assert system.step().messages == ["10000", "10001", "10010"] and not calls  # it fits: no choice
    system.reset(["00001"])
    rec = system.step(["00111"])
    assert calls == [([0b00111], [0b10000, 0b10001, 0b10010])]
    assert rec.messages == ["10001", "10010"] and rec.dropped == ["00111", "10000"]


def test_groups_rank_candidates_within_their_group_and_set_their_order() -> None:
    ps = parse_rules("00001 / 10000 priority=1\n00001 / 10000 priority=5\n00001 / 10001\n")
    system = ProductionSystem(ps, group=np.array([0, 1, 1]), local=np.array([0, 0, 1]), by_group=True)
    got = system.candidates([0, 1, 2], by_group=True)
    assert sorted((c.group, c.message, c.order) for c in got) == [(0, 16, 0), (1, 16, 1 << 32), (1, 17, 1 << 32 | 1)]
    assert system.producers is system.producers and system.labels == ["p1", "p2", "p3"]
    system.load(ps)  # one group again, the list kept
    assert {c.group for c in system.candidates([0, 1, 2], by_group=True)} == {0}


@pytest.mark.parametrize("matcher", MATCHERS)
def test_candidates_matched_elsewhere_make_the_list_and_nothing_is_matched_here(matcher: str) -> None:
    system = ProductionSystem(parse_rules("00001 / 10000\n"), capacity=2, matcher=matcher)
    system.reset(["00001"])
    made = system.advance(["00010"], [Candidate(0b11000, 0, 1.0, 0), Candidate(0b11001, 3, 1.0, 1)])
    assert not made.matched and made.satisfied() == () and made.step == 1
    assert list(made.values()) == [0b00010, 0b11001] and made.dropped == [0b11000]  # over capacity: priority
    assert system.list_rows().tolist() == [[0b00010], [0b11001]]


def test_a_part_of_a_list_fires_its_negated_productions_when_the_whole_is_not_empty() -> None:
    system = ProductionSystem(parse_rules("~00001 / 10000\n"))
    assert system.satisfied_by([]) == [] and system.satisfied_by([], whole=5) == [0]
    assert system.satisfied_by(np.zeros((0, 1), dtype=np.uint64), whole=0) == []


def test_robots_are_numbered_from_one_in_the_multi_robot_api() -> None:
    prog = parse_program("a: 00011 / 10000\n")
    mrc = MRCSystem([RobotSpec("x", prog), RobotSpec("y", prog)], payload=3)
    assert [mrc.robot_of(i) for i in range(2)] == [(1, 0), (2, 0)]
    mrc.set_strengths(2, [7.0])
    assert mrc.strengths.tolist()[1] == 7.0
    for bad in (0, 3):
        with pytest.raises(ConfigError, match=f"no robot {bad}: the system has robots 1..2"):
            mrc.set_strengths(bad, [1.0])
        with pytest.raises(ConfigError, match=f"no robot {bad}"):
            mrc.set_program(bad, prog)

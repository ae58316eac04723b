"""Interpretation conflicts: every contradictory pair, every resolver."""

from __future__ import annotations

from itertools import combinations

import pytest

from mrcps import ConfigError
from mrcps.mrc.commands import Command, RobotCommand
from mrcps.mrc.conflicts import EXECUTION_ORDER, PRECEDENCE, conflicting, resolve

C = Command
ALL = [RobotCommand(k) for k in C if k not in (C.EXECUTE, C.SHOW, C.IMAGE)] + [
    RobotCommand(C.EXECUTE, 1),
    RobotCommand(C.EXECUTE, 2),
]
EXPECTED = {
    frozenset(p)
    for p in [
        *combinations([C.LEFT, C.RIGHT, C.TURN, C.ALIGN, C.SCAN], 2),
        (C.HALT, C.MOVE),
        (C.HALT, C.FAST),
        (C.MOVE, C.FAST),
        (C.COUPLE, C.UNCOUPLE),
        (C.UNCOUPLE, C.MOVE),
        (C.UNCOUPLE, C.FAST),
        (C.SCAN, C.MOVE),
        (C.SCAN, C.FAST),
        (C.GRASP, C.EXECUTE),
        (C.EXECUTE,),
    ]
}


def test_conflict_relation_is_exactly_the_documented_one() -> None:
    for a, b in combinations(ALL, 2):
        expected = frozenset((a.kind, b.kind)) in EXPECTED
        assert conflicting(a, b) == expected == conflicting(b, a), (a, b)
    assert not conflicting(RobotCommand(C.LEFT), RobotCommand(C.LEFT))


def test_precedence_avoiding_danger_wins() -> None:
    for winner, loser in [
        (C.HALT, C.FAST),
        (C.HALT, C.MOVE),
        (C.TURN, C.ALIGN),
        (C.TURN, C.LEFT),
        (C.TURN, C.RIGHT),
        (C.ALIGN, C.LEFT),
    ]:
        kept, conflicts = resolve([RobotCommand(loser), RobotCommand(winner)])
        assert kept == [RobotCommand(winner)]
        assert len(conflicts) == 1 and conflicts[0].kept == (RobotCommand(winner),)


def test_non_conflicting_commands_run_in_execution_order() -> None:
    cmds = [RobotCommand(C.FAST), RobotCommand(C.TURN), RobotCommand(C.COUPLE)]
    kept, conflicts = resolve(cmds)
    assert conflicts == [] and [c.kind for c in kept] == [C.COUPLE, C.TURN, C.FAST]
    assert set(EXECUTION_ORDER) == set(PRECEDENCE) == set(C)


def test_priority_resolver_prefers_the_higher_priority_posting() -> None:
    left, turn = RobotCommand(C.LEFT), RobotCommand(C.TURN)
    kept, conflicts = resolve([left, turn], "priority", {left: 5, turn: 0})
    assert kept == [left] and conflicts[0].kept == (left,)
    kept, _ = resolve([left, turn], "priority", {})  # ties fall back to precedence
    assert kept == [turn]


def test_refuse_resolver_drops_everything_in_conflict() -> None:
    cmds = [RobotCommand(C.LEFT), RobotCommand(C.RIGHT), RobotCommand(C.HALT)]
    kept, conflicts = resolve(cmds, "refuse")
    assert kept == [RobotCommand(C.HALT)] and conflicts[0].kept == ()


def test_three_way_and_duplicates() -> None:
    cmds = [RobotCommand(C.LEFT), RobotCommand(C.RIGHT), RobotCommand(C.ALIGN), RobotCommand(C.LEFT)]
    kept, conflicts = resolve(cmds)
    assert kept == [RobotCommand(C.ALIGN)] and len(conflicts) == 3
    e1, e2 = RobotCommand(C.EXECUTE, 1), RobotCommand(C.EXECUTE, 2)
    assert resolve([e2, e1])[0] == [e1]


def test_unknown_resolver() -> None:
    with pytest.raises(ConfigError, match="unknown conflict resolver"):
        resolve([], "vote")

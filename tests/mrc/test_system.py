"""The multi-robot system: separate matching on one shared list, fairness, commands."""

from __future__ import annotations

import pytest
from conftest import CLYDE

from mrcps import ConfigError, ProductionSystem
from mrcps.mrc.commands import Codebook, Command, RobotCommand
from mrcps.mrc.program import load_program, parse_program
from mrcps.mrc.robot import RobotState
from mrcps.mrc.system import MRCSystem, RobotSpec

CLYDE_PROG = load_program(CLYDE)


def clyde_fleet(n: int, **kw: object) -> MRCSystem:
    return MRCSystem([RobotSpec(f"r{j}", CLYDE_PROG) for j in range(1, n + 1)], **kw)  # type: ignore[arg-type]


def test_each_robot_behaves_as_the_single_robot_program() -> None:
    mrc = clyde_fleet(3, payload=3)
    L = mrc.layout
    # robot 2 sees the elephant far away; robot 3 sees a close elephant
    init = [L.encode(2, "external", "011"), L.encode(3, "external", "010")]
    run = mrc.run(init)
    records = list(run)
    single = ProductionSystem(CLYDE_PROG.relative_set())  # type: ignore[arg-type]
    for j, rel in [(2, "00011"), (3, "00010")]:
        expected = [r.messages for r in single.run([rel])]
        got = [[m[L.primary_bits :] for m in r.messages if L.decode(m).robot == j] for r in records]
        assert got[: len(expected)] == expected
    assert records[1].robots[1].commands == ["HALT"] and records[1].robots[2].commands == ["TURN"]
    assert records[2].robots[2].commands == ["FAST"]
    assert mrc.robots[2].state.motion == "fast" and mrc.robots[2].state.heading == 180.0
    assert run.end is not None and run.end.end == "halt"


def test_only_control_segment_messages_become_commands() -> None:
    prog = parse_program("00000 / 01000\n00001 / 10011\n")  # internal 01000 looks like a HALT payload
    mrc = MRCSystem([RobotSpec("a", prog)], payload=3)
    L = mrc.layout
    mrc.reset([L.encode(1, "external", "000"), L.encode(1, "external", "001")])
    rec = mrc.step()
    assert rec.robots[0].commands == ["FAST"]
    # a control message in another robot's segment is not this robot's command
    two = MRCSystem([RobotSpec("a", prog), RobotSpec("b", prog)], payload=3)
    two.reset([two.layout.encode(2, "control", "000")])
    assert two.robots[0].state.halted and two.step().robots[0].commands == []


def test_refusals_and_unknown_codes_are_recorded_not_raised() -> None:
    prog = parse_program("00000 / 10100\n00001 / 10111\n")  # ALIGN with nothing in view; 111 unassigned
    mrc = MRCSystem([RobotSpec("a", prog)], payload=3)
    L = mrc.layout
    mrc.reset([L.encode(1, "external", "000"), L.encode(1, "external", "001")])
    robot = mrc.step().to_json()["robots"]["1"]
    assert robot["commands"] == ["ALIGN"]
    reasons = {r["command"]: r["reason"] for r in robot["refused"]}
    assert "vision cone" in reasons["ALIGN"] and "no command in the codebook" in reasons["code 111"]
    assert mrc.robots[0].state == RobotState()


def test_conflicts_are_resolved_and_recorded() -> None:
    mrc = clyde_fleet(1, payload=3)
    L = mrc.layout
    mrc.reset([L.encode(1, "external", "001"), L.encode(1, "external", "010")])  # a duck and a close elephant
    rec = mrc.step()
    assert rec.robots[0].commands == ["TURN"]
    assert [c.to_json() for c in rec.robots[0].conflicts] == [{"commands": ["TURN", "LEFT"], "kept": ["TURN"]}]
    mrc = clyde_fleet(1, payload=3, conflicts="refuse")
    mrc.reset([L.encode(1, "external", "001"), L.encode(1, "external", "010")])
    assert mrc.step().robots[0].commands == []


def test_fairness_stops_one_robot_starving_the_others() -> None:
    greedy = parse_program("\n".join(f"g{i}: 00000 / 01{i:03b} priority=5" for i in range(8)))
    modest = parse_program("m: 00000 / 01000\n")
    specs = [RobotSpec("greedy", greedy), RobotSpec("modest", modest)]
    for fairness, modest_kept in [(False, False), (True, True)]:
        mrc = MRCSystem(specs, payload=3, capacity=4, fairness=fairness)
        L = mrc.layout
        mrc.reset([L.encode(1, "external", "000"), L.encode(2, "external", "000")])
        rec = mrc.step()
        assert len(rec.messages) == 4 and len(rec.dropped) == 5
        assert (L.encode(2, "internal", "000") in rec.messages) is modest_kept


def test_fair_selection_with_random_policies_is_seeded() -> None:
    prog = parse_program("\n".join(f"g{i}: 00000 / 01{i:03b} strength={i + 1}" for i in range(8)))
    out = []
    for _ in range(2):
        mrc = MRCSystem(
            [RobotSpec("a", prog), RobotSpec("b", prog)],
            payload=3,
            capacity=6,
            fairness=True,
            policy="strength",
            seed=9,
        )
        L = mrc.layout
        mrc.reset([L.encode(1, "external", "000"), L.encode(2, "external", "000")])
        rec = mrc.step()
        mine = [L.decode(m).robot for m in rec.messages]
        assert mine.count(1) == 3 and mine.count(2) == 3 and rec.drew_random
        out.append(rec.messages)
    assert out[0] == out[1]


def test_codebook_per_robot_and_priority_resolver() -> None:
    prog = parse_program("a: 00000 / 10001 priority=3\nb: 00000 / 10010\n")
    custom = Codebook({"001": "RIGHT", "010": "LEFT"}, 3)
    mrc = MRCSystem([RobotSpec("x", prog, custom)], payload=3, conflicts="priority")
    mrc.reset([mrc.layout.encode(1, "external", "000")])
    assert mrc.step().robots[0].commands == ["RIGHT"]  # priority 3 beats precedence (LEFT first)
    assert mrc.codebooks[0].command("001") == RobotCommand(Command.RIGHT)


def test_bad_systems() -> None:
    with pytest.raises(ConfigError, match="at least one robot"):
        MRCSystem([])
    with pytest.raises(ConfigError, match="distinct"):
        MRCSystem([RobotSpec("a", CLYDE_PROG), RobotSpec("a", CLYDE_PROG)])
    with pytest.raises(ConfigError, match="wider"):
        MRCSystem([RobotSpec("a", CLYDE_PROG)], payload=2)
    with pytest.raises(ConfigError, match="resolver"):
        MRCSystem([RobotSpec("a", CLYDE_PROG)], conflicts="vote")


def test_protected_messages_count_against_m_and_a_robot_has_a_bounded_share() -> None:
    greedy = parse_program("\n".join(f"g{i}: 00000 / @self.posted:{i:03b}" for i in range(8)))
    modest = parse_program("m: 00000 / 01000\n")
    specs = [RobotSpec("greedy", greedy), RobotSpec("modest", modest)]
    layout = MRCSystem(specs, payload=3).layout
    for share, modest_kept in [(None, True), (4, False)]:
        mrc = MRCSystem(
            specs,
            payload=3,
            capacity=4,
            fairness=True,
            protect=[layout.segment(1, "posted-global").pattern],
            protect_share=share,
        )
        assert mrc.protect_share == (2 if share is None else 4)  # default: ceil(m / (r + 1))
        mrc.reset([layout.encode(1, "external", "000"), layout.encode(2, "external", "000")])
        rec = mrc.step()
        assert len(rec.messages) == 4  # the list never holds more than m, protected messages included
        assert (layout.encode(2, "internal", "000") in rec.messages) is modest_kept


def test_a_primary_tag_above_r_names_no_robot() -> None:
    prog = parse_program("00000 / 10000\n")
    mrc = MRCSystem([RobotSpec("a", prog), RobotSpec("b", prog)], payload=3)  # 2-bit tags: 3 is no robot
    rec = mrc.reset(["1110000"])
    assert [r.commands for r in rec.robots] == [[], []]


def test_set_program_recompiles_one_robot_and_keeps_the_others_strengths_and_the_list() -> None:
    mrc = clyde_fleet(3, payload=3, policy="bid")
    mrc.set_strengths(1, [float(i) for i in range(7)])  # robots are numbered 1…r
    mrc.set_strengths(3, [9.0] * 7)
    mrc.reset([mrc.layout.encode(2, "external", "011")])
    before = mrc.messages
    mrc.set_program(2, parse_program("only: 00011 / 10001 strength=4\n"), [4.0])
    assert mrc.messages == before and len(mrc.productions) == 15
    assert list(mrc.strengths[:7]) == [float(i) for i in range(7)] and list(mrc.strengths[8:]) == [9.0] * 7
    assert mrc.robot_of(7) == (2, 0) and mrc.step().robots[1].commands == ["LEFT"]
    with pytest.raises(ConfigError):  # a program that does not compile changes nothing
        mrc.set_program(2, parse_program("@2.posted:000 / @3.posted:001\n"))
    assert len(mrc.productions) == 15

"""Every constraint of the robot state model (paper §III, assumptions 1–4)."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from mrcps.mrc.commands import Command, RobotCommand
from mrcps.mrc.robot import Robot, RobotState

C = Command


def cmd(kind: Command, n: int | None = None) -> RobotCommand:
    return RobotCommand(kind, n)


@dataclass
class Scene:
    """Surroundings with one object at a bearing, optionally within reach."""

    bearing: float | None = None
    reach: bool = False

    def nearest_in_cone(self, robot: int, state: RobotState) -> float | None:
        return self.bearing

    def graspable(self, robot: int, state: RobotState) -> object | None:
        return "rat" if self.reach and self.bearing is not None and state.heading == self.bearing else None


def refused(robot: Robot, command: RobotCommand, scene: Scene | None = None) -> str:
    before = robot.state
    out = robot.apply(command, scene)
    assert not out.applied and out.reason
    assert robot.state == before  # a refused command leaves the robot as it was
    return out.reason


def test_motion_needs_coupling() -> None:
    r = Robot(state=RobotState(coupled=False))
    assert "coupled" in refused(r, cmd(C.MOVE))
    assert "coupled" in refused(r, cmd(C.FAST))
    assert r.apply(cmd(C.COUPLE)).applied and r.state.coupled
    assert r.apply(cmd(C.MOVE)).applied and r.state.motion == "move"
    assert r.apply(cmd(C.FAST)).applied and r.state.motion == "fast"


def test_uncouple_only_after_halt() -> None:
    r = Robot()
    r.apply(cmd(C.MOVE))
    assert "after HALT" in refused(r, cmd(C.UNCOUPLE))
    r.apply(cmd(C.HALT))
    assert r.state.halted and r.apply(cmd(C.UNCOUPLE)).applied and not r.state.coupled


def test_scan_only_when_halted() -> None:
    r = Robot(state=RobotState(heading=30.0))
    assert r.apply(cmd(C.SCAN)).applied and r.state.heading == 30.0
    r.apply(cmd(C.FAST))
    assert "halted" in refused(r, cmd(C.SCAN))


def test_grasp_only_aligned_object_within_reach() -> None:
    r = Robot()
    assert "within reach" in refused(r, cmd(C.GRASP), Scene())
    assert "within reach" in refused(r, cmd(C.GRASP), Scene(bearing=40.0, reach=True))  # not aligned yet
    scene = Scene(bearing=40.0, reach=True)
    assert r.apply(cmd(C.ALIGN), scene).applied and r.state.heading == 40.0
    assert r.apply(cmd(C.GRASP), scene).applied and r.state.holding == "rat"
    far = Robot(state=RobotState(heading=40.0))
    assert "within reach" in refused(far, cmd(C.GRASP), Scene(bearing=40.0, reach=False))


def test_execute_only_up_to_n() -> None:
    r = Robot(subroutines=2)
    assert r.apply(cmd(C.EXECUTE, 2)).applied and r.state.executed == 2
    assert "1..2" in refused(r, cmd(C.EXECUTE, 3))
    assert "1..0" in refused(Robot(), cmd(C.EXECUTE, 1))


def test_align_needs_an_object_in_the_cone() -> None:
    assert "vision cone" in refused(Robot(), cmd(C.ALIGN), Scene())


def test_turning_while_coupled_turns_the_course() -> None:
    r = Robot(epsilon=10.0)
    for kind, heading in [(C.LEFT, 10.0), (C.RIGHT, 0.0), (C.RIGHT, 350.0), (C.TURN, 170.0)]:
        assert r.apply(cmd(kind)).applied
        assert (r.state.heading, r.state.course) == (heading, heading)
    r.apply(cmd(C.ALIGN), Scene(bearing=90.0))
    assert (r.state.heading, r.state.course) == (90.0, 90.0)


def test_turning_uncoupled_leaves_the_course() -> None:
    r = Robot(epsilon=10.0)
    r.apply(cmd(C.UNCOUPLE))
    r.apply(cmd(C.LEFT))
    r.apply(cmd(C.TURN))
    assert (r.state.heading, r.state.course) == (190.0, 0.0)
    r.apply(cmd(C.COUPLE))
    assert r.state.course == 190.0  # coupling aligns the motion vector with the vision vector


def test_move_and_fast_last_until_halt() -> None:
    r = Robot()
    r.apply(cmd(C.FAST))
    r.apply(cmd(C.LEFT))
    assert r.state.motion == "fast"
    r.apply(cmd(C.HALT))
    assert r.state.halted


@pytest.mark.parametrize("kind", [C.SHOW, C.IMAGE])
def test_expert_commands_are_never_run_by_the_system(kind: Command) -> None:
    assert "expert command" in refused(Robot(), cmd(kind, 1))

"""Controllers outside the production system: a ``random`` robot's, and the commands the
PettingZoo adapter gives (:meth:`~mrcps.sim.simulation.Simulation.drive`).

A ``random`` robot draws, each step, one command its state model accepts now (HALT when none
is), from the random controllers' own generator; the adapter's commands are resolved for
interpretation conflicts as a robot's control messages are, then applied.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

from mrcps.mrc.commands import Command, RobotCommand
from mrcps.mrc.conflicts import resolve
from mrcps.mrc.robot import Outcome

if TYPE_CHECKING:
    from mrcps.sim.simulation import Simulation

__all__ = ["apply_commands", "random_outcome"]


def random_outcome(sim: Simulation, j: int) -> Outcome:
    """Robot ``j``'s random controller: one legal command of its codebook (else HALT), applied."""
    robot = sim.mrc.robots[j - 1]
    commands = [c for _, c in sim.mrc.codebooks[j - 1].items()]
    legal = robot.legal(commands, sim) or [RobotCommand(Command.HALT)]
    return robot.apply(legal[int(sim.ctrl_rng.integers(len(legal)))], sim)


def apply_commands(
    sim: Simulation, commands: Mapping[int, Sequence[RobotCommand]]
) -> tuple[list[list[Outcome]], dict[int, int]]:
    """Each robot's ``commands`` (by robot index from 1) resolved for conflicts and applied to its
    state model: each robot's outcomes in index order, and the conflicts each lost."""
    outcomes: list[list[Outcome]] = []
    conflicts: dict[int, int] = {}
    for j, robot in enumerate(sim.mrc.robots, 1):
        kept, lost = resolve(commands.get(j, []), sim.mrc.conflicts)
        outcomes.append([robot.apply(c, sim) for c in kept])
        conflicts[j] = len(lost)
    return outcomes, conflicts

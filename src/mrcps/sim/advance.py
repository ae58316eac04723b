"""One advance of the simulated world (paper §III–IV, step 4): after the robots' state models
applied their commands, the world counts what they did, moves, is scored, and runs the locks.

:func:`advance` is the one world step: :meth:`~mrcps.sim.simulation.Simulation.read` (a
production-system step) and :meth:`~mrcps.sim.simulation.Simulation.drive` (controllers outside
the production system) both end in it, and differ only in what they hand it: the list's
messages for the lock protocol, or ``None`` when the robots have no productions to post REQUEST
and UNLOCK (the lock supervisor then acts for them, :meth:`~mrcps.sim.lock_supervisor.LockSupervisor.step`),
and the step record the judges score, or ``None``.

The world moves: robots along their course (walls and the locks' safety interlock stop them; a
robot's bumper turns it to face the arena's centre), the rats within reach of a robot that moved
are caught, then rats flee, Clyde wanders, ducks and humans stroll (:class:`~mrcps.sim.motion.Physics`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from mrcps.mrc.commands import Command
from mrcps.mrc.robot import Outcome
from mrcps.sim.lock_supervisor import INTERLOCK
from mrcps.sim.world import Occupant, bearing

if TYPE_CHECKING:
    from mrcps.sim.simulation import Simulation
    from mrcps.trace import StepRecord

__all__ = ["advance", "count_outcomes", "move_robots"]


def advance(
    sim: Simulation,
    step: int,
    outcomes: Iterable[tuple[int, Sequence[Outcome]]] | None,
    conflicts: Mapping[int, int],
    values: list[int] | None,
    record: StepRecord | None,
) -> None:
    """Advance ``sim``'s world by step ``step``.

    Args:
        sim: the simulation.
        step: the step number.
        outcomes: each robot's outcomes this step, as (robot index, outcomes) pairs in robot
            order; ``None``: nothing acted and the world does not move (step 0).
        conflicts: interpretation conflicts lost, per robot index (from 1).
        values: the list's messages, for the lock protocol; ``None``: the robots have no
            productions (the lock supervisor requests and releases for them).
        record: the step's record, for the judges; ``None``: no judges are asked.
    """
    sim.step_index = step
    scoring = sim.scoring
    before = scoring.metrics.snapshot()
    if outcomes is not None:
        scoring.metrics.add("conflicts", list(conflicts), np.array(list(conflicts.values()), dtype=np.int64))
        count_outcomes(sim, outcomes)
        move_robots(sim)
        sim.physics.move_occupants()
        scoring.count_world(sim.physics)
    scoring.metrics.add("lock_waits", sim.lock_supervisor.step(step, values))
    if sim.trails:
        sim.bodies.record()
    judged = ((judge, judge(sim, record)) for judge in sim.judges) if record is not None else ()
    scoring.score(before, judged, step)


def count_outcomes(sim: Simulation, outcomes: Iterable[tuple[int, Sequence[Outcome]]]) -> None:
    """Count refusals, note the SCANs applied, and take grasped rats out of the robots' arms (they
    run off elsewhere).

    Args:
        sim: the simulation.
        outcomes: (robot index, its outcomes) pairs, in robot order.
    """
    refused, interlocked, grasped = [], [], []
    for j, outs in outcomes:
        for o in outs:
            if not o.applied:
                refused.append(j)
                if o.reason is not None and o.reason.endswith(f"({INTERLOCK})"):
                    interlocked.append(j)
            elif o.command is not None and o.command.kind is Command.GRASP:
                grasped.append(j)
            elif o.command is not None and o.command.kind is Command.SCAN:
                sim.cameras.scan(j)
    metrics = sim.scoring.metrics
    metrics.add("commands_refused", refused)
    metrics.add("interlock_refusals", interlocked)
    for j in grasped:
        robot = sim.mrc.robots[j - 1]
        held = robot.state.holding
        if isinstance(held, Occupant) and held.kind == "rat":
            metrics.add("rats_grasped", [j])
            sim.physics.respawn(np.array([held.id]))
        robot.state = replace(robot.state, holding=None)


def move_robots(sim: Simulation) -> None:
    """Every moving robot along its course; then the rats within reach of a robot that moved are caught."""
    cfg, robots, physics, metrics = sim.cfg, sim.mrc.robots, sim.physics, sim.scoring.metrics
    moving = [(j, r.state) for j, r in enumerate(robots, 1) if r.state.motion is not None]
    if not moving:
        return
    idx = np.array([j for j, _ in moving], dtype=np.int64)
    course = np.array([s.course for _, s in moving])
    speed = np.array([cfg.robot_fast_speed if s.motion == "fast" else cfg.robot_speed for _, s in moving])
    moved = physics.move_robots(idx, course, speed, sim.lock_supervisor.holder)
    cx, cy, b = cfg.width / 2, cfg.height / 2, physics.bodies
    for k in np.flatnonzero(moved.wall_x | moved.wall_y).tolist():
        # the bumper turns a robot stopped by a wall to face the arena's centre, where its camera
        # finds something to react to (the paper's program does nothing while it sees nothing)
        st, j = moving[k][1], int(idx[k])
        heading = bearing(float(b.x[j - 1]), float(b.y[j - 1]), cx, cy)
        robots[j - 1].state = replace(st, motion=None, heading=heading, course=heading if st.coupled else st.course)
    for k in np.flatnonzero(moved.lock_wait).tolist():
        robots[idx[k] - 1].state = replace(moving[k][1], motion=None)
    sim.lock_supervisor.stopped(moved.blocked)
    metrics.add("wall_stops", idx[moved.wall_x | moved.wall_y])
    metrics.add("interlock_refusals", idx[moved.lock_wait])
    catcher, rats = physics.catches(idx)
    metrics.add("rats_caught", catcher)
    physics.respawn(rats)

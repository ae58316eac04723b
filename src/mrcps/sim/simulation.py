"""The simulation loop (paper §III–IV): camera → production step → commands → robots → world.

:class:`Simulation` is at once the multi-robot system's *outside world* (it posts the
camera messages, the motion detector's reports and the supervisor's lock messages into
each list, and reads every finished list) and its robots' *surroundings* (what ALIGN
aims at, what GRASP can take, which motion the locks forbid). One step:

1. the world posts camera, motion and lock messages into list ``t``;
2. every robot's production set is matched against list ``t-1`` (in the MRC system);
3. control messages on list ``t`` become commands, conflicts are resolved, and the
   robots' state models apply them (``random`` robots draw one legal command instead);
4. the world moves: robots along their course (walls and locks stop them), rats flee,
   Clyde wanders, ducks and humans stroll; metrics are counted; locks are released,
   requested and granted.

An empty list never ends a simulation: the world keeps posting and a run goes its full
number of steps.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import replace
from typing import Any

import numpy as np

from mrcps.bits import to_bits
from mrcps.mrc.commands import Command, RobotCommand
from mrcps.mrc.robot import Outcome, RobotState
from mrcps.mrc.system import MRCStepRecord, MRCSystem
from mrcps.mrc.tags import TagLayout
from mrcps.sim.camera import Sighting, camera_payload, in_cone
from mrcps.sim.locks import LockManager
from mrcps.sim.scenario import Scenario
from mrcps.sim.world import Body, Occupant, WorldConfig, angle_diff, bearing, step, wander
from mrcps.trace import StepRecord

__all__ = ["METRICS", "Simulation"]

METRICS = (
    "rats_caught",
    "rats_grasped",
    "steps_near_elephant",
    "elephant_contacts",
    "robot_collisions",
    "commands_refused",
    "conflicts",
    "lock_waits",
    "wall_stops",
)

# content types of the supervisor's global messages and of robots' lock requests
MOTION, NEED, GRANT, HOLD, REQUEST = "00", "01", "10", "11", "11"


class Simulation:
    """One seeded run of a scenario.

    Args:
        scenario: the scenario.
        seed: overrides the scenario's seed.
        system_overrides: options passed on to the multi-robot system (capacity, policy, …).
    """

    def __init__(self, scenario: Scenario, *, seed: int | None = None, **system_overrides: Any) -> None:
        self.scenario = scenario
        self.cfg: WorldConfig = scenario.world
        self.seed = scenario.seed if seed is None else seed
        world_seq, ctrl_seq, sys_seq = np.random.SeedSequence(self.seed).spawn(3)
        self.rng = np.random.default_rng(world_seq)
        self.ctrl_rng = np.random.default_rng(ctrl_seq)
        options = {"seed": int(sys_seq.generate_state(1)[0]), **system_overrides}
        system = scenario.system
        layout = TagLayout(len(system.robots), int(system.options["payload"]))
        # the supervisor's global messages and the robots' lock requests: never dropped by capacity selection
        protect = [layout.segment().pattern, layout.addressed(None, 0)] if self.cfg.locks else []
        self.mrc: MRCSystem = system.build(surroundings=self, protect=protect, **options)
        self.layout = self.mrc.layout
        self.qbits = max(1, (self.cfg.quadrants - 1).bit_length())
        self.n = len(self.mrc.specs)
        self.occupants: list[Occupant] = []
        self.bodies: list[Body] = []
        self._place()
        self.locks = LockManager(self.cfg.quadrants, self.cfg.lock_grace) if self.cfg.locks else None
        if self.locks is not None:
            for b in self.bodies:
                self.locks.take(b.index, self.cfg.quadrants_overlapped(b.x, b.y, b.radius))
        self.metrics: list[dict[str, int]] = [dict.fromkeys(METRICS, 0) for _ in range(self.n)]
        self.collisions_total = 0
        self._colliding: set[tuple[int, int]] = set()
        self._contact: set[int] = set()
        self._blocked: dict[int, frozenset[int]] = {}
        self._new_grants: list[tuple[int, frozenset[int]]] = []
        self.camera_log: dict[int, list[tuple[str, Sighting]]] = {}
        self.step_index = 0
        self.observers: list[Callable[[Simulation, StepRecord], None]] = []
        #: extra judgements: ``judge(sim, record) -> {robot index: payoff}`` (a person or a script)
        self.judges: list[Callable[[Simulation, StepRecord], dict[int, float]]] = []
        self.payoff = [0.0] * self.n
        self.last_payoff = [0.0] * self.n

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["observers"] = []  # pictures and callbacks are not part of a checkpoint
        return state

    # --- placement ----------------------------------------------------------------------------

    def _free_point(self, r: float, avoid: list[tuple[float, float, float]]) -> tuple[float, float]:
        cfg = self.cfg
        for _ in range(1000):
            x = float(self.rng.uniform(r, cfg.width - r))
            y = float(self.rng.uniform(r, cfg.height - r))
            if all(math.hypot(x - ax, y - ay) >= ar for ax, ay, ar in avoid):
                return x, y
        return float(self.rng.uniform(r, cfg.width - r)), float(self.rng.uniform(r, cfg.height - r))

    def _place(self) -> None:
        cfg = self.cfg
        kinds = ["elephant"] * int(cfg.elephant) + ["human"] * cfg.humans + ["duck"] * cfg.ducks + ["rat"] * cfg.rats
        for i, kind in enumerate(kinds):
            x, y = self._free_point(4.0, [])
            self.occupants.append(Occupant(i, kind, x, y, float(self.rng.uniform(0, 360))))
        clyde = [(o.x, o.y, 15.0) for o in self.occupants if o.kind == "elephant"]
        used: set[int] = set()
        r = cfg.robot_radius
        for j in range(1, self.n + 1):
            for _ in range(1000):
                x, y = self._free_point(r, clyde)
                q = cfg.quadrants_overlapped(x, y, r)
                if len(q) == 1 and not (q & used):
                    break
            used |= q
            self.bodies.append(Body(j, x, y, r, [(x, y)]))
            self.mrc.robots[j - 1].state = replace(
                self.mrc.robots[j - 1].state, heading=float(self.rng.uniform(0, 360))
            )
            st = self.mrc.robots[j - 1].state
            self.mrc.robots[j - 1].state = replace(st, course=st.heading)

    # --- surroundings --------------------------------------------------------------------------

    def sightings(self, robot: int, state: RobotState | None = None) -> list[Sighting]:
        """What robot ``robot``'s camera sees now, nearest first."""
        st = state or self.mrc.robots[robot - 1].state
        return in_cone(self.bodies[robot - 1], st, self.occupants, self.cfg)

    def nearest_in_cone(self, robot: int, state: RobotState) -> float | None:
        """Bearing of the nearest occupant in the vision cone."""
        seen = self.sightings(robot, state)
        return seen[0].bearing if seen else None

    def graspable(self, robot: int, state: RobotState) -> object | None:
        """The nearest small occupant aligned in the vision vector and within reach."""
        body = self.bodies[robot - 1]
        for s in self.sightings(robot, state):
            aligned = angle_diff(s.bearing, state.heading) <= self.cfg.align_tolerance
            if s.occupant.small and aligned and s.distance <= body.radius + self.cfg.reach + s.occupant.radius:
                return s.occupant
        return None

    def motion_blocked(self, robot: int, state: RobotState) -> str | None:
        """With locks, moving along the course into a quadrant the robot does not hold is refused."""
        if self.locks is None:
            return None
        body = self.bodies[robot - 1]
        rad = math.radians(state.course)
        d = body.radius / 2
        x = min(max(body.x + d * math.cos(rad), body.radius), self.cfg.width - body.radius)
        y = min(max(body.y + d * math.sin(rad), body.radius), self.cfg.height - body.radius)
        need = self.cfg.quadrants_overlapped(x, y, body.radius) - self.locks.held(robot)
        if not need:
            return None
        self._blocked[robot] = need
        holders = sorted({self.locks.holder.get(q, 0) for q in need} - {0})
        by = f" (held by robot {', '.join(map(str, holders))})" if holders else ""
        return f"quadrant {', '.join(map(str, sorted(need)))} is not held by this robot{by}"

    # --- the outside world --------------------------------------------------------------------

    def _content(self, kind: str, quadrant: int) -> str:
        bits = kind + format(quadrant, f"0{self.qbits}b")
        return bits.ljust(self.layout.content_bits, "0")

    def post(self, step: int) -> list[str]:
        """Camera messages, motion reports and lock messages for list ``step``."""
        L, cfg = self.layout, self.cfg
        out: list[str] = []
        self.camera_log = {}
        for j in range(1, self.n + 1):
            seen = self.sightings(j)[: cfg.max_camera_messages]
            msgs = [(L.encode_padded(j, "external", camera_payload(s, cfg)), s) for s in seen]
            self.camera_log[j] = msgs
            out += [m for m, _ in msgs]
        if cfg.motion_detector:
            for j, robot in enumerate(self.mrc.robots, 1):
                if robot.state.motion is not None:
                    b = self.bodies[j - 1]
                    out.append(L.addressed(0, j, self._content(MOTION, cfg.quadrant_of(b.x, b.y))))
        if self.locks is not None:
            for j, need in sorted(self._blocked.items()):
                out += [L.addressed(0, j, self._content(NEED, q)) for q in sorted(need)]
            fresh = {(j, q) for j, qs in self._new_grants for q in qs}
            for q, j in sorted(self.locks.holder.items()):
                out.append(L.addressed(0, j, self._content(GRANT if (j, q) in fresh else HOLD, q)))
            self._blocked = {}
            self._new_grants = []
        return out

    def has_more(self, step: int) -> bool:
        """Always: a simulation runs its full number of steps."""
        return True

    def read(self, record: StepRecord) -> None:
        """Apply the random controllers, move the world, count, and run the locks."""
        assert isinstance(record, MRCStepRecord)
        self.step_index = record.step
        outcomes: list[list[Outcome]] = [list(r.outcomes) for r in record.robots]
        before = [dict(m) for m in self.metrics]
        if record.step > 0:
            for j, spec in enumerate(self.mrc.specs):
                if spec.controller == "random":
                    outcomes[j].append(self._random_command(j + 1))
            self._count_commands(record, outcomes)
            self._move_robots()
            self._move_occupants()
            self._count_world()
        if self.locks is not None:
            self._run_locks(record)
        for b in self.bodies:
            b.trail.append((b.x, b.y))
        self._score(before, record)
        for observe in self.observers:
            observe(self, record)

    def _score(self, before: list[dict[str, int]], record: StepRecord | None) -> None:
        """This step's payoff per robot: the scenario's payoff function plus any judges."""
        pay = [self.scenario.payoff(b, m) for b, m in zip(before, self.metrics, strict=True)]
        if record is not None:
            for judge in self.judges:
                for j, extra in judge(self, record).items():
                    pay[j - 1] += float(extra)
        self.last_payoff = pay
        self.payoff = [t + p for t, p in zip(self.payoff, pay, strict=True)]

    def drive(self, commands: dict[int, list[RobotCommand]]) -> list[list[Outcome]]:
        """Run one step for controllers outside the production system (the PettingZoo adapter).

        Each robot's commands are resolved for conflicts and applied to its state model; then
        the world moves exactly as in a production-system step. With locks, a blocked robot's
        needed quadrants are requested for it.

        Returns:
            Each robot's outcomes, in index order.
        """
        from mrcps.mrc.conflicts import resolve

        self.step_index += 1
        before = [dict(m) for m in self.metrics]
        outcomes: list[list[Outcome]] = []
        n_conflicts: list[int] = []
        for j, robot in enumerate(self.mrc.robots, 1):
            kept, conflicts = resolve(commands.get(j, []), self.mrc.conflicts)
            outcomes.append([robot.apply(c, self) for c in kept])
            n_conflicts.append(len(conflicts))
        for j, outs in enumerate(outcomes):
            self.metrics[j]["conflicts"] += n_conflicts[j]
            self._apply_outcomes(j, outs)
        self._move_robots()
        self._move_occupants()
        self._count_world()
        if self.locks is not None:
            for j, need in sorted(self._blocked.items()):
                self.locks.request(j, need, self.step_index)
            self._release_and_grant(self.step_index)
            self._blocked = {}
        for b in self.bodies:
            b.trail.append((b.x, b.y))
        self._score(before, None)
        return outcomes

    def _random_command(self, j: int) -> Outcome:
        robot = self.mrc.robots[j - 1]
        commands = [c for _, c in self.mrc.codebooks[j - 1].items()]
        legal = robot.legal(commands, self) or [RobotCommand(Command.HALT)]
        return robot.apply(legal[int(self.ctrl_rng.integers(len(legal)))], self)

    def _count_commands(self, record: MRCStepRecord, outcomes: list[list[Outcome]]) -> None:
        for j, outs in enumerate(outcomes):
            self.metrics[j]["conflicts"] += len(record.robots[j].conflicts)
            self._apply_outcomes(j, outs)

    def _apply_outcomes(self, j: int, outs: list[Outcome]) -> None:
        """Count refusals and take grasped rats out of the robot's arm (they run off elsewhere)."""
        m = self.metrics[j]
        m["commands_refused"] += sum(not o.applied for o in outs)
        for o in outs:
            if o.applied and o.command is not None and o.command.kind is Command.GRASP:
                held = self.mrc.robots[j].state.holding
                if isinstance(held, Occupant) and held.kind == "rat":
                    m["rats_grasped"] += 1
                    self._respawn(held)
                self.mrc.robots[j].state = replace(self.mrc.robots[j].state, holding=None)

    def _move_robots(self) -> None:
        cfg = self.cfg
        for j, (body, robot) in enumerate(zip(self.bodies, self.mrc.robots, strict=True), 1):
            st = robot.state
            if st.motion is None:
                continue
            speed = cfg.robot_fast_speed if st.motion == "fast" else cfg.robot_speed
            n = max(1, math.ceil(speed / (body.radius / 2)))
            dx, dy = speed / n * math.cos(math.radians(st.course)), speed / n * math.sin(math.radians(st.course))
            for _ in range(n):
                nx, ny = body.x + dx, body.y + dy
                r = body.radius
                if not (r <= nx <= cfg.width - r and r <= ny <= cfg.height - r):
                    # walls stop a robot; its bumper turns it to face back into the arena
                    heading = st.heading
                    if not r <= nx <= cfg.width - r:
                        heading = 180.0 - heading
                    if not r <= ny <= cfg.height - r:
                        heading = -heading
                    heading %= 360.0
                    course = heading if st.coupled else st.course
                    robot.state = replace(st, motion=None, heading=heading, course=course)
                    self.metrics[j - 1]["wall_stops"] += 1
                    break
                if self.locks is not None:
                    need = cfg.quadrants_overlapped(nx, ny, r) - self.locks.held(j)
                    if need:
                        robot.state = replace(st, motion=None)
                        self._blocked[j] = need
                        self.metrics[j - 1]["lock_waits"] += 1
                        break
                body.x, body.y = nx, ny
            self._catch_rats(j, body)

    def _catch_rats(self, j: int, body: Body) -> None:
        for o in self.occupants:
            if o.kind == "rat" and math.hypot(o.x - body.x, o.y - body.y) <= body.radius + self.cfg.reach + o.radius:
                self.metrics[j - 1]["rats_caught"] += 1
                self._respawn(o)

    def _respawn(self, o: Occupant) -> None:
        avoid = [(b.x, b.y, 25.0) for b in self.bodies]
        o.x, o.y = self._free_point(o.radius, avoid)
        o.heading = float(self.rng.uniform(0, 360))

    def _move_occupants(self) -> None:
        cfg = self.cfg
        for o in self.occupants:
            if o.kind == "rat":
                near = min(self.bodies, key=lambda b: math.hypot(b.x - o.x, b.y - o.y), default=None)
                if near is not None and math.hypot(near.x - o.x, near.y - o.y) < cfg.rat_flee_distance:
                    o.heading = (bearing(near.x, near.y, o.x, o.y) + float(self.rng.normal(0, 20))) % 360
                    step(o, cfg.rat_flee_speed, cfg)
                else:
                    wander(o, cfg.rat_speed, cfg.turn_sigma, self.rng, cfg)
            elif o.kind == "elephant":
                wander(o, cfg.elephant_speed, cfg.turn_sigma / 2, self.rng, cfg)
            else:
                wander(o, cfg.stroll_speed, cfg.turn_sigma, self.rng, cfg)

    def _count_world(self) -> None:
        cfg = self.cfg
        clyde = next((o for o in self.occupants if o.kind == "elephant"), None)
        for j, body in enumerate(self.bodies):
            m = self.metrics[j]
            if clyde is not None:
                d = math.hypot(clyde.x - body.x, clyde.y - body.y)
                if d <= cfg.close_distance:
                    m["steps_near_elephant"] += 1
                touching = d < body.radius + clyde.radius
                if touching and j not in self._contact:
                    m["elephant_contacts"] += 1
                (self._contact.add if touching else self._contact.discard)(j)
        colliding = set()
        for a in range(self.n):
            for b in range(a + 1, self.n):
                ba, bb = self.bodies[a], self.bodies[b]
                if math.hypot(ba.x - bb.x, ba.y - bb.y) < ba.radius + bb.radius:
                    colliding.add((a, b))
        for a, b in colliding - self._colliding:
            self.collisions_total += 1
            self.metrics[a]["robot_collisions"] += 1
            self.metrics[b]["robot_collisions"] += 1
        self._colliding = colliding

    def _release_and_grant(self, step_no: int) -> None:
        assert self.locks is not None
        for j, body in enumerate(self.bodies, 1):
            occupied = self.cfg.quadrants_overlapped(body.x, body.y, body.radius)
            self.locks.entered(j, occupied)
            self.locks.release_unoccupied(j, occupied, step_no)
        self.locks.expire(step_no)
        self._new_grants = self.locks.grant(step_no)

    def _run_locks(self, record: StepRecord) -> None:
        assert self.locks is not None
        L, step_no = self.layout, record.step
        wanted: dict[int, set[int]] = {}
        i = L.primary_bits
        for v in record.values:
            bits = to_bits(v, L.width)
            if bits[i : i + 2] != "11" or bits[i + 2 : i + 2 + i] != "0" * i:
                continue
            sender = int(bits[:i], 2)
            content = bits[i + 2 + i :]
            if 1 <= sender <= self.n and content[:2] == REQUEST:
                q = int(content[2 : 2 + self.qbits], 2)
                if q < self.cfg.quadrants:
                    wanted.setdefault(sender, set()).add(q)
        for j, qs in sorted(wanted.items()):
            self.locks.request(j, qs, step_no)
        self._release_and_grant(step_no)

    # --- running -------------------------------------------------------------------------------

    def run(self, steps: int | None = None) -> Iterator[MRCStepRecord]:
        """Run ``steps`` steps (default: the scenario's), yielding each step's record."""
        n = self.scenario.steps if steps is None else steps
        for record in self.mrc.run((), self, max_steps=n):
            assert isinstance(record, MRCStepRecord)
            yield record

    def trace_line(self, record: StepRecord) -> dict[str, Any]:
        """A ``--trace`` line: the step record plus every robot's position (``"world"``)."""
        line = record.to_json()
        line["world"] = {str(b.index): [round(b.x, 3), round(b.y, 3)] for b in self.bodies}
        return line

    def metrics_json(self) -> dict[str, Any]:
        """Run totals and per-robot metrics."""
        totals: dict[str, Any] = {k: sum(m[k] for m in self.metrics) for k in METRICS}
        totals["robot_collisions"] = self.collisions_total
        totals["lock_grants"] = self.locks.grants if self.locks is not None else 0
        totals["payoff"] = round(sum(self.payoff), 6)
        totals["robots"] = {
            str(j): {"name": spec.name, **self.metrics[j - 1], "payoff": round(self.payoff[j - 1], 6)}
            for j, spec in enumerate(self.mrc.specs, 1)
        }
        return totals

"""The simulation loop (paper §III–IV): camera → production step → commands → robots → world.

:class:`Simulation` is at once the multi-robot system's *outside world* (it posts the
camera messages, the motion detector's reports and the supervisor's lock messages into
each list, and reads every finished list) and its robots' *surroundings* (what ALIGN
aims at, what GRASP can take, which motion the locks forbid). It composes the parts of
the world: the bodies and their physics (:mod:`mrcps.sim.motion`), the cameras and the
motion detector (:mod:`mrcps.sim.camera`), the quadrant locks (:mod:`mrcps.sim.locks`)
and the metrics and payoff (:mod:`mrcps.sim.metrics`). One step:

1. the world posts camera, motion and lock messages into list ``t``;
2. every robot's production set is matched against list ``t-1`` (in the MRC system);
3. control messages on list ``t`` become commands, conflicts are resolved, and the
   robots' state models apply them (``random`` robots draw one legal command instead);
4. the world moves: robots along their course (walls and the locks' safety interlock stop
   them), rats flee, Clyde wanders, ducks and humans stroll; metrics are counted; the
   supervisor reads the robots' UNLOCK and REQUEST messages on the list, releases and grants,
   and prepares the next list's NEED, GRANT and LEFT notices (:meth:`Simulation._supervise`).

Every part works on arrays of all robots and occupants with a spatial index
(:mod:`mrcps.sim.spatial`): a step costs O(robots + occupants). Python touches one robot at
a time only to read and replace its state model's :class:`~mrcps.mrc.robot.RobotState`.

An empty list never ends a simulation: the world keeps posting and a run goes its full
number of steps.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from mrcps.errors import ConfigError
from mrcps.limits import MAX_PAYOFF
from mrcps.mrc.commands import Command, RobotCommand
from mrcps.mrc.robot import Outcome, RobotState
from mrcps.mrc.system import MRCStepRecord, MRCSystem
from mrcps.mrc.tags import TagLayout
from mrcps.sim.camera import CameraImage, Sighting, graspable_in, look, motion_messages
from mrcps.sim.locks import GRANT, LEFT, NEED, REQUEST, UNLOCK, LockManager, SupervisorCodec
from mrcps.sim.metrics import METRICS, Metrics
from mrcps.sim.motion import Physics
from mrcps.sim.scenario import Scenario
from mrcps.sim.world import Bodies, Occupant, Occupants, WorldConfig, bearing
from mrcps.trace import StepRecord

__all__ = ["INTERLOCK", "METRICS", "Simulation"]

#: rays of the supervisor's look-ahead fan on each side of a robot's course
FAN = 3
#: the mark that ends the reason of a MOVE or FAST the safety interlock refused
INTERLOCK = "interlock"


class Simulation:
    """One seeded run of a scenario.

    Args:
        scenario: the scenario.
        seed: overrides the scenario's seed.
        trails: keep every robot's path (a snapshot of the positions each step, in
            ``bodies.snapshots``: :func:`~mrcps.sim.render.draw_world`'s trails,
            :func:`~mrcps.sim.render.save_trajectories` without a plot, ``Body.trail``). Off by
            default, so a run's memory does not grow with its steps; the command line's pictures are
            drawn from the step lines instead (:mod:`mrcps.sim.outputs`).
        system_overrides: options passed on to the multi-robot system (capacity, policy, …).

    Raises:
        ConfigError: a seed that is not an integer >= 0; with locks, fewer quadrants than robots
            (each starts in one of its own).
    """

    def __init__(
        self, scenario: Scenario, *, seed: int | None = None, trails: bool = False, **system_overrides: Any
    ) -> None:
        self.scenario = scenario
        #: whether every step's positions are kept (``bodies.snapshots``)
        self.trails = bool(trails)
        self.cfg: WorldConfig = scenario.world
        self.seed = scenario.seed if seed is None else seed
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer) or self.seed < 0:
            raise ConfigError(f"seed: expected an integer >= 0, got {self.seed!r}")
        self.seed = int(self.seed)
        world_seq, ctrl_seq, sys_seq = np.random.SeedSequence(self.seed).spawn(3)
        self.rng = np.random.default_rng(world_seq)
        self.ctrl_rng = np.random.default_rng(ctrl_seq)
        options = {"seed": int(sys_seq.generate_state(1)[0]), **system_overrides}
        system = scenario.system
        if self.cfg.locks and self.cfg.quadrants < len(system.robots):
            raise ConfigError(
                f"with locks every robot needs a quadrant of its own: "
                f"{self.cfg.quadrants} quadrants, {len(system.robots)} robots"
            )
        layout = TagLayout(len(system.robots), int(system.options["payload"]))
        # the supervisor's messages (locks, motion reports) exist only when the scenario turns them on
        supervisor = self.cfg.locks or self.cfg.motion_detector
        self._codec = SupervisorCodec(layout, self.cfg.quadrants) if supervisor else None
        protect = self.codec.protected() if self.cfg.locks else []
        self.mrc: MRCSystem = system.build(surroundings=self, protect=protect, **options)
        self.layout = self.mrc.layout
        self.n = len(self.mrc.specs)
        self.physics = Physics(self.cfg, self.n, self.rng)
        for robot, heading in zip(self.mrc.robots, self.physics.start_heading.tolist(), strict=True):
            robot.state = replace(robot.state, heading=heading, course=heading)
        self.locks = self._start_locks()
        self.metrics = Metrics(self.n)
        #: the metric counts before the last step (the trace's per-step events are the difference)
        self.counts_before = self.metrics.snapshot()
        self.collisions_total = 0
        self._colliding = np.zeros(0, dtype=np.int64)
        self._contact = np.zeros(self.n, dtype=bool)
        self._blocked: dict[int, frozenset[int]] = {}
        self._fresh = np.zeros(self.cfg.quadrants if self.cfg.locks else 0, dtype=bool)
        #: the supervisor's next NEED and LEFT notices, as (robot, quadrant) rows
        self._need = np.zeros((0, 2), dtype=np.int64)
        self._left = np.zeros((0, 2), dtype=np.int64)
        self._image: CameraImage | None = None
        self._single: tuple[int, float, tuple[int, int], CameraImage] | None = None
        self._log: CameraImage | None = None
        self._scanned: list[int] = []  # robots whose SCAN was applied: the next image is all around them
        self._panorama: tuple[CameraImage, set[int]] | None = None
        self._random_robots = [j for j, spec in enumerate(self.mrc.specs, 1) if spec.controller == "random"]
        self.step_index = 0
        self.observers: list[Callable[[Simulation, StepRecord], None]] = []
        #: extra judgements: ``judge(sim, record) -> {robot index: payoff}`` (a person or a script)
        self.judges: list[Callable[[Simulation, StepRecord], dict[int, float]]] = []
        self._total = np.zeros(self.n)
        #: each robot's payoff so far and in the last step (plain floats, robot ``j`` at ``j - 1``)
        self.payoff: list[float] = [0.0] * self.n
        self.last_payoff: list[float] = [0.0] * self.n

    def _start_locks(self) -> LockManager | None:
        """With locks, the lock table, each robot holding the quadrants it starts in."""
        if not self.cfg.locks:
            return None
        locks = LockManager(self.cfg.quadrants, self.cfg.lock_grace)
        cells, over = self.cfg.overlaps(self.bodies.x, self.bodies.y, self.bodies.radius)
        for j in range(1, self.n + 1):
            locks.take(j, cells[j - 1][over[j - 1]].tolist())
        return locks

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["observers"] = []  # pictures and callbacks are not part of a checkpoint
        state["_image"] = state["_single"] = None
        return state

    @property
    def bodies(self) -> Bodies:
        """The robots' bodies (robot ``j`` is ``bodies[j - 1]``)."""
        return self.physics.bodies

    @property
    def occupants(self) -> Occupants:
        """The occupants (occupant ``i`` is ``occupants[i]``)."""
        return self.physics.occupants

    # --- surroundings --------------------------------------------------------------------------

    def _headings(self) -> np.ndarray:
        return np.fromiter((r.state.heading for r in self.mrc.robots), dtype=np.float64, count=self.n)

    def _versions(self) -> tuple[int, int]:
        ph = self.physics
        return ph.bodies.version, ph.occupants.version

    def camera(self) -> CameraImage:
        """Every robot's camera image now (computed once per change of the world)."""
        img, headings = self._image, self._headings()
        if img is None or img.versions != self._versions() or not (img.heading == headings).all():
            img = look(self.bodies, headings, self.occupants, self.physics.occupant_grid(), self.cfg)
            self._image = img
        return img

    def _image_for(self, robot: int, state: RobotState) -> CameraImage:
        """An image holding robot ``robot``'s view with ``state``'s heading (the step's image when it matches)."""
        img = self._image
        if img is not None and img.heading_of(robot) == state.heading and img.versions == self._versions():
            return img
        s = self._single
        if s is not None and s[0] == robot and s[1] == state.heading and s[2] == self._versions():
            return s[3]
        heading = np.array([state.heading])
        img = look(self.bodies, heading, self.occupants, self.physics.occupant_grid(), self.cfg, np.array([robot]))
        self._single = (robot, state.heading, self._versions(), img)
        return img

    def sightings(self, robot: int, state: RobotState | None = None) -> list[Sighting]:
        """What robot ``robot``'s camera sees now, nearest first."""
        st = state or self.mrc.robots[robot - 1].state
        return self._image_for(robot, st).sightings(robot)

    def nearest_in_cone(self, robot: int, state: RobotState) -> float | None:
        """Bearing of the nearest occupant in the vision cone."""
        return self._image_for(robot, state).nearest_bearing(robot)

    def graspable(self, robot: int, state: RobotState) -> object | None:
        """The nearest small occupant aligned in the vision vector and within reach."""
        img = self._image_for(robot, state)
        i = graspable_in(img, robot, state.heading, self.bodies.radius + self.cfg.reach, self.cfg)
        return None if i is None else self.occupants[i]

    def motion_blocked(self, robot: int, state: RobotState) -> str | None:
        """The safety interlock: with locks, moving along the course into a quadrant the robot does not hold is refused.

        With correct lock productions this never happens (the robot halts and requests first);
        each refusal counts as an ``interlock_refusals``. In ``motion`` mode the quadrants the
        disc is in now must be held too (a halted robot may have yielded them).
        """
        if self.locks is None:
            return None
        b, cfg = self.bodies, self.cfg
        r, rad = b.radius, math.radians(state.course)
        x0, y0 = float(b.x[robot - 1]), float(b.y[robot - 1])
        x = min(max(x0 + r / 2 * math.cos(rad), r), cfg.width - r)
        y = min(max(y0 + r / 2 * math.sin(rad), r), cfg.height - r)
        holder = self.locks.holder
        over = cfg.quadrants_overlapped(x, y, r)
        if cfg.lock_mode == "motion":
            over |= cfg.quadrants_overlapped(x0, y0, r)
        need = sorted(q for q in over if holder[q] != robot)
        if not need:
            return None
        self._blocked[robot] = frozenset(need)
        holders = sorted({int(holder[q]) for q in need} - {0})
        by = f" (held by robot {', '.join(map(str, holders))})" if holders else ""
        return f"quadrant {', '.join(map(str, need))} is not held by this robot{by} ({INTERLOCK})"

    # --- the outside world --------------------------------------------------------------------

    @property
    def camera_log(self) -> Mapping[int, list[tuple[str, Sighting]]]:
        """The camera messages of the last list posted, per robot, with what they show."""
        if self._log is None:
            return {}
        return _CameraLog(self._log, self.layout, self.cfg, self._panorama)

    @property
    def codec(self) -> SupervisorCodec:
        """The supervisor's message codec (locks, motion reports).

        Raises:
            ConfigError: the scenario has neither locks nor the motion detector.
        """
        if self._codec is None:
            raise ConfigError("this scenario posts no supervisor messages (no locks, no motion detector)")
        return self._codec

    def post(self, step: int) -> list[int]:
        """Camera messages, motion reports and lock messages for list ``step`` (as ints)."""
        img = self.camera()
        self._log = img
        robots, values = img.messages(self.layout, self.cfg)
        self._panorama = None
        if self._scanned:  # SCAN: these robots' image processors report all around them this step
            idx = np.array(sorted(set(self._scanned)), dtype=np.int64)
            pano = look(
                self.bodies, self._headings(), self.occupants, self.physics.occupant_grid(), self.cfg, idx, 180.0
            )
            values = np.concatenate([values[~np.isin(robots, idx)], pano.messages(self.layout, self.cfg)[1]])
            self._panorama, self._scanned = (pano, set(idx.tolist())), []
        parts = [values]
        moving = [j for j, r in enumerate(self.mrc.robots, 1) if r.state.motion is not None]
        if self.cfg.motion_detector and moving:
            idx, b = np.array(moving, dtype=np.int64), self.bodies
            parts.append(motion_messages(self.codec, idx, self.cfg.quadrants_of(b.x[idx - 1], b.y[idx - 1])))
        if self.locks is not None:
            parts += self._lock_messages()
        return [v for p in parts for v in p.tolist()]

    def _lock_messages(self) -> list[np.ndarray]:
        """NEED (by robot, quadrant), GRANT for every fresh grant, then LEFT (by robot, quadrant)."""
        assert self.locks is not None
        need, left = self._need, self._left
        fresh = np.flatnonzero(self._fresh)
        self._fresh[:] = False
        return [
            self.codec.encode(need[:, 0], np.full(len(need), NEED), need[:, 1]),
            self.codec.encode(self.locks.holder[fresh], np.full(len(fresh), GRANT), fresh),
            self.codec.encode(left[:, 0], np.full(len(left), LEFT), left[:, 1]),
        ]

    def has_more(self, step: int) -> bool:
        """Always: a simulation runs its full number of steps."""
        return True

    def read(self, record: StepRecord) -> None:
        """Apply the random controllers, move the world, count, and run the locks."""
        if not isinstance(record, MRCStepRecord):
            raise TypeError("a Simulation reads the records of its multi-robot system")
        self.step_index = record.step
        before = self.metrics.snapshot()
        if record.step > 0:
            # only the robots that had control messages did anything (record.acted): O(those), not O(r)
            outcomes: dict[int, Sequence[Outcome]] = {j + 1: r.outcomes for j, r in record.acted.items()}
            for j in self._random_robots:
                outcomes[j] = [*outcomes.get(j, ()), self._random_command(j)]
            conflicts = self.metrics.column("conflicts")
            for j, r in record.acted.items():
                if r.conflicts:
                    conflicts[j] += len(r.conflicts)
            self._count_outcomes(sorted(outcomes.items()))
            self._move_world()
        if self.locks is not None:
            self._supervise(record.values, record.step)
        if self.trails:
            self.bodies.record()
        self._score(before, record)
        for observe in self.observers:
            observe(self, record)

    def _score(self, before: np.ndarray, record: StepRecord | None) -> None:
        """This step's payoff per robot: the scenario's payoff function plus any judges."""
        self.counts_before = before
        pay = self.scenario.payoff.step(before, self.metrics.counts)
        if record is not None:
            for judge in self.judges:
                for j, extra in judge(self, record).items():
                    value = float(extra)
                    if not abs(value) <= MAX_PAYOFF:  # NaN too: the payoff stays finite (limits.MAX_PAYOFF)
                        what = "not finite" if not math.isfinite(value) else f"past {MAX_PAYOFF:g} (MAX_PAYOFF)"
                        raise ConfigError(
                            f"judge {getattr(judge, '__qualname__', judge)}: step {record.step}, robot {j}: "
                            f"a payoff of {value!r} is {what}"
                        )
                    pay[j - 1] += value
        self._total = self._total + pay
        self.last_payoff, self.payoff = pay.tolist(), self._total.tolist()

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
        before = self.metrics.snapshot()
        outcomes: list[list[Outcome]] = []
        for j, robot in enumerate(self.mrc.robots, 1):
            kept, conflicts = resolve(commands.get(j, []), self.mrc.conflicts)
            outcomes.append([robot.apply(c, self) for c in kept])
            self.metrics.counts[j - 1, METRICS.index("conflicts")] += len(conflicts)
        self._count_outcomes(enumerate(outcomes, 1))
        self._move_world()
        if self.locks is not None:  # no productions to post REQUEST and UNLOCK: the supervisor acts for them
            for j, need in sorted(self._blocked.items()):
                self.locks.request(j, need, self.step_index)
            self._blocked = {}
            self._release_and_grant(self.step_index)
        if self.trails:
            self.bodies.record()
        self._score(before, None)
        return outcomes

    def _random_command(self, j: int) -> Outcome:
        robot = self.mrc.robots[j - 1]
        commands = [c for _, c in self.mrc.codebooks[j - 1].items()]
        legal = robot.legal(commands, self) or [RobotCommand(Command.HALT)]
        return robot.apply(legal[int(self.ctrl_rng.integers(len(legal)))], self)

    def _apply_outcomes(self, j: int, outs: Sequence[Outcome]) -> None:
        """Count robot ``j + 1``'s refusals and take grasped rats out of its arm."""
        self._count_outcomes([(j + 1, outs)])

    def _count_outcomes(self, outcomes: Iterable[tuple[int, Sequence[Outcome]]]) -> None:
        """Count refusals and take grasped rats out of the robots' arms (they run off elsewhere).

        Args:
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
                    self._scanned.append(j)
        self.metrics.add("commands_refused", refused)
        self.metrics.add("interlock_refusals", interlocked)
        for j in grasped:
            robot = self.mrc.robots[j - 1]
            held = robot.state.holding
            if isinstance(held, Occupant) and held.kind == "rat":
                self.metrics.add("rats_grasped", [j])
                self.physics.respawn(np.array([held.id]))
            robot.state = replace(robot.state, holding=None)

    # --- the world moves ----------------------------------------------------------------------

    def _move_world(self) -> None:
        self._move_robots()
        self.physics.move_occupants()
        self._count_world()

    def _move_robots(self) -> None:
        """Every moving robot along its course; then the rats within reach of a robot that moved are caught."""
        cfg, robots = self.cfg, self.mrc.robots
        moving = [(j, r.state) for j, r in enumerate(robots, 1) if r.state.motion is not None]
        if not moving:
            return
        idx = np.array([j for j, _ in moving], dtype=np.int64)
        course = np.array([s.course for _, s in moving])
        speed = np.array([cfg.robot_fast_speed if s.motion == "fast" else cfg.robot_speed for _, s in moving])
        holder = self.locks.holder if self.locks is not None else None
        moved = self.physics.move_robots(idx, course, speed, holder)
        cx, cy = cfg.width / 2, cfg.height / 2
        for k in np.flatnonzero(moved.wall_x | moved.wall_y).tolist():
            # the bumper turns a robot stopped by a wall to face the arena's centre, where its camera
            # finds something to react to (the paper's program does nothing while it sees nothing)
            st, j = moving[k][1], int(idx[k])
            heading = bearing(float(self.bodies.x[j - 1]), float(self.bodies.y[j - 1]), cx, cy)
            course_k = heading if st.coupled else st.course
            robots[idx[k] - 1].state = replace(st, motion=None, heading=heading, course=course_k)
        for k in np.flatnonzero(moved.lock_wait).tolist():
            robots[idx[k] - 1].state = replace(moving[k][1], motion=None)
        self._blocked.update(moved.blocked)
        self.metrics.add("wall_stops", idx[moved.wall_x | moved.wall_y])
        self.metrics.add("interlock_refusals", idx[moved.lock_wait])
        catcher, rats = self.physics.catches(idx)
        self.metrics.add("rats_caught", catcher)
        self.physics.respawn(rats)

    def _count_world(self) -> None:
        near, touching = self.physics.near_elephants()
        self.metrics.column("steps_near_elephant")[near] += 1
        self.metrics.column("elephant_contacts")[touching & ~self._contact] += 1
        self._contact = touching
        pairs = self.physics.colliding_pairs()
        if len(pairs):
            new = np.setdiff1d(pairs, self._colliding, assume_unique=True)
            self.collisions_total += len(new)
            self.metrics.add("robot_collisions", np.concatenate([new // self.n, new % self.n]) + 1)
        self._colliding = pairs

    # --- locks ---------------------------------------------------------------------------------

    def _supervise(self, values: list[int], step: int) -> None:
        """The supervisor reads the robots' Unlocks and Locks on list ``step`` and prepares its next notices.

        Unlocks first (a quadrant is released only on its holder's UNLOCK, and in ``occupancy``
        mode only once the holder's disc has left it), then requests and grants; then, for the
        next list, NEED for the unheld quadrants each robot's course look-ahead reaches (or the
        interlock stopped it at), and LEFT for the held quadrants it no longer needs.
        """
        assert self.locks is not None
        claims = self._claims()
        senders, quadrants = self.codec.requests(values, UNLOCK)
        if len(senders):
            self._unlock(senders, quadrants, claims)
        senders, quadrants = self.codec.requests(values, REQUEST)
        self._request(senders, quadrants, step)
        self.locks.expire(step)
        for _robot, qs in self.locks.grant(step):
            self._fresh[sorted(qs)] = True
        self._notices(step, claims)
        self.metrics.add("lock_waits", self.locks.waiting())

    def _unlock(
        self, senders: np.ndarray, quadrants: np.ndarray, claims: tuple[np.ndarray, np.ndarray, np.ndarray, int]
    ) -> None:
        """Release each quadrant its holder unlocked, unless its disc is in it or its course
        claims it again by now (``motion`` mode: a halted robot's is released all the same)."""
        assert self.locks is not None
        _, cells, valid, _ = claims
        rows = senders - 1
        claimed = (valid[rows] & (cells[rows] == quadrants[:, None])).any(axis=1)
        halted_ok, robots = self.cfg.lock_mode == "motion", self.mrc.robots
        for j, q, kept in zip(senders.tolist(), quadrants.tolist(), claimed.tolist(), strict=True):
            if not kept or (halted_ok and robots[j - 1].state.motion is None):
                self.locks.unlock(j, q)

    def _claims(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """Every robot's claim: the quadrants its disc overlaps now and ahead of it.

        Ahead is the fan of courses within the vision cone (``cone_half_angle`` either side
        of the course, every 15°: where an ALIGN on what the camera sees can turn it), out to
        :attr:`~mrcps.sim.world.WorldConfig.lock_lookahead` steps at the fast speed, in
        sub-steps of half a radius: what the robot could cover before a HALT posted in answer
        to a NEED reaches it. A robot whose course a TURN, LEFT or RIGHT on one of the next two
        lists will change also claims the fan around each course it will take
        (:meth:`_turned_courses`), so that the HALT its productions post in answer to the NEED
        comes no later than the motion along the new course. Returns ``(robot, cells, valid,
        k)``, the first three of shape ``(n, K)`` (robot indices from 1); the first ``k``
        columns are the disc where it is.
        """
        course = np.fromiter((s.state.course for s in self.mrc.robots), np.float64, self.n)
        cells, valid, k = self._fan(course)
        parts, masks = [cells], [valid]
        for turned, courses in self._turned_courses():
            after = course.copy()
            after[turned - 1] = courses
            more, more_valid, _ = self._fan(after)
            mask = np.zeros(self.n, dtype=bool)
            mask[turned - 1] = True
            parts.append(more[:, k:])
            masks.append(more_valid[:, k:] & mask[:, None])
        cells, valid = np.concatenate(parts, axis=1), np.concatenate(masks, axis=1)
        robot = np.broadcast_to(np.arange(1, self.n + 1)[:, None], cells.shape)
        return robot, cells, valid, k

    def _fan(self, course_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """The quadrants each robot's disc overlaps now and along the fan around ``course_deg``."""
        b, cfg, r = self.bodies, self.cfg, self.bodies.radius
        ahead = cfg.lock_lookahead * cfg.robot_fast_speed + r / 2
        d = np.arange(1, math.ceil(ahead / (r / 2)) + 1) * (r / 2)
        fan = np.radians(np.linspace(-cfg.cone_half_angle, cfg.cone_half_angle, 2 * FAN + 1))
        rays = (np.radians(course_deg)[:, None] + fan[None, :])[:, :, None]  # (n, rays, 1)
        x = np.clip(b.x[:, None, None] + d * np.cos(rays), r, cfg.width - r).reshape(self.n, -1)
        y = np.clip(b.y[:, None, None] + d * np.sin(rays), r, cfg.height - r).reshape(self.n, -1)
        x, y = np.concatenate([b.x[:, None], x], axis=1), np.concatenate([b.y[:, None], y], axis=1)
        cells, valid = cfg.overlaps(x.ravel(), y.ravel(), r)
        k = cells.shape[1]
        return cells.reshape(self.n, -1), valid.reshape(self.n, -1), k

    def _turned_courses(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The courses TURN, LEFT and RIGHT will set on the next two lists, for the robots they turn.

        The supervisor reads what the robots post for the next list (the productions the
        current list satisfies: :meth:`~mrcps.mrc.system.MRCSystem.posts_of`), and, with the
        camera messages it will post beside them, the list they make, whose matches give the
        commands of the list after it. A NEED on the next list is answered by a HALT on the
        list after, which beats (precedence) a FAST there and stops the robot before a motion
        along the new course. Returns, per list, ``(robots from 1, courses in degrees)``.
        """
        mrc = self.mrc
        posts = mrc.posts_of(mrc.satisfied_now())
        camera = self.camera().messages(self.layout, self.cfg)[1].tolist()
        later = mrc.posts_of(mrc.satisfied_by([*camera, *posts])) if posts or camera else []
        heading = {j: r.state.heading for j, r in enumerate(mrc.robots, 1) if r.state.coupled}
        out = []
        for commands in (mrc.commands_in(posts), mrc.commands_in(later)):
            robots: list[int] = []
            courses: list[float] = []
            for j, kept in commands.items():
                if j not in heading:
                    continue
                h = heading[j]
                for c in kept:
                    if c.kind is Command.TURN:
                        h += 180.0
                    elif c.kind is Command.LEFT:
                        h += mrc.robots[j - 1].epsilon
                    elif c.kind is Command.RIGHT:
                        h -= mrc.robots[j - 1].epsilon
                h %= 360.0
                if h != heading[j]:
                    heading[j] = h
                    robots.append(j)
                    courses.append(h)
            if robots:
                out.append((np.array(robots, dtype=np.int64), np.array(courses, dtype=np.float64)))
        return out

    def _notices(self, step: int, claims: tuple[np.ndarray, np.ndarray, np.ndarray, int]) -> None:
        """NEED and LEFT for the next list, from the robots' ``claims`` and the lock table."""
        assert self.locks is not None
        locks, cfg = self.locks, self.cfg
        robot, cells, valid, k = claims
        here = valid.copy()
        here[:, k:] = False  # the disc where it is now
        mine = locks.holder[cells] == robot
        locks.granted_at[cells[here & mine]] = locks.ENTERED
        want = valid & ~mine
        pairs = np.stack([robot[want], cells[want]], axis=1)
        blocked = [(j, q) for j, qs in sorted(self._blocked.items()) for q in sorted(qs)]
        self._blocked = {}
        pairs = np.concatenate([pairs, np.array(blocked, dtype=np.int64).reshape(-1, 2)])
        self._need = np.unique(pairs, axis=0)
        kept = np.zeros(locks.quadrants, dtype=bool)
        kept[cells[valid & mine]] = True  # a held quadrant its holder still claims
        held = locks.holder != 0
        done = (locks.granted_at == locks.ENTERED) | (step - locks.granted_at >= locks.grace)
        left = np.flatnonzero(held & ~kept & done)
        if cfg.lock_mode == "motion":
            left = np.union1d(left, self._yields())
        self._left = np.stack([locks.holder[left], left], axis=1).astype(np.int64)

    def _yields(self) -> np.ndarray:
        """``motion`` mode: the quadrants a pending request wants that a halted robot holds (it is asked to yield)."""
        assert self.locks is not None
        holder, robots = self.locks.holder, self.mrc.robots
        out = {
            q
            for req in self.locks.pending
            for q in req.quadrants
            if holder[q] not in (0, req.robot) and robots[holder[q] - 1].state.motion is None
        }
        return np.array(sorted(out), dtype=np.int64)

    def _request(self, senders: np.ndarray, quadrants: np.ndarray, step: int) -> None:
        assert self.locks is not None
        if not len(senders):
            return
        order = np.lexsort((quadrants, senders))
        senders, quadrants = senders[order], quadrants[order]
        cuts = np.flatnonzero(np.diff(senders)) + 1
        for s, qs in zip(np.split(senders, cuts), np.split(quadrants, cuts), strict=True):
            self.locks.request(int(s[0]), qs.tolist(), step)

    def _release_and_grant(self, step: int) -> None:
        """Without productions (:meth:`drive`): release what a robot's disc left, then grant."""
        assert self.locks is not None
        b = self.bodies
        cells, over = self.cfg.overlaps(b.x, b.y, b.radius)
        self.locks.settle(cells, over, step)
        self.locks.expire(step)
        for _robot, qs in self.locks.grant(step):
            self._fresh[sorted(qs)] = True

    # --- running -------------------------------------------------------------------------------

    def run(self, steps: int | None = None) -> Iterator[MRCStepRecord]:
        """Run ``steps`` steps (default: the scenario's), yielding each step's record."""
        n = self.scenario.steps if steps is None else steps
        for record in self.mrc.run((), self, max_steps=n):
            assert isinstance(record, MRCStepRecord)
            yield record

    def trace_line(self, record: StepRecord) -> dict[str, Any]:
        """A ``--trace`` step line of ``record`` (:func:`mrcps.sim.tracefile.step_line`)."""
        from mrcps.sim.tracefile import step_line

        return step_line(self, record)

    def trace_header(self, steps: int | None = None) -> dict[str, Any]:
        """The ``--trace`` header line (:func:`mrcps.sim.tracefile.header`)."""
        from mrcps.sim.tracefile import header

        return header(self, steps)

    def metrics_json(self) -> dict[str, Any]:
        """Run totals and per-robot metrics."""
        totals: dict[str, Any] = self.metrics.totals()
        totals["robot_collisions"] = self.collisions_total
        totals["lock_grants"] = self.locks.grants if self.locks is not None else 0
        totals["payoff"] = round(sum(self.payoff), 6)
        pay = self.payoff
        totals["robots"] = {
            str(j): {"name": spec.name, **self.metrics[j - 1], "payoff": round(pay[j - 1], 6)}
            for j, spec in enumerate(self.mrc.specs, 1)
        }
        return totals


class _CameraLog(Mapping[int, list[tuple[str, Sighting]]]):
    """Robot → its camera messages (bit strings) with their sightings, built on demand (a robot that
    scanned: its all-around image)."""

    def __init__(
        self,
        image: CameraImage,
        layout: TagLayout,
        cfg: WorldConfig,
        panorama: tuple[CameraImage, set[int]] | None = None,
    ) -> None:
        self.image, self.layout, self.cfg, self.panorama = image, layout, cfg, panorama

    def __getitem__(self, robot: int) -> list[tuple[str, Sighting]]:
        if not 1 <= robot <= len(self.image.start) - 1:
            raise KeyError(robot)
        image = self.image
        if self.panorama is not None and robot in self.panorama[1]:
            image = self.panorama[0]
        seen = image.sightings(robot)[: self.cfg.max_camera_messages]
        robots, values = image.messages(self.layout, self.cfg)
        mine = values[robots == robot].tolist()
        return [(format(v, f"0{self.layout.width}b"), s) for v, s in zip(mine, seen, strict=True)]

    def __iter__(self) -> Iterator[int]:
        return iter(range(1, len(self.image.start)))

    def __len__(self) -> int:
        return len(self.image.start) - 1

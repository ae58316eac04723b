"""The lock supervisor: the quadrant-lock protocol the system supervisor runs each step (paper §IV).

:class:`LockSupervisor` owns the lock table (:class:`~mrcps.sim.locks.LockManager`) and the
protocol's pending state: the NEED and LEFT notices it posts on the next list, the quadrants
freshly granted (each posts one GRANT), and the robots the safety interlock stopped (with the
quadrants each needed). Each step (:meth:`LockSupervisor.step`):

1. with productions, it reads the robots' UNLOCK and REQUEST messages on the list: a quadrant
   is released only on its holder's UNLOCK (and in ``occupancy`` mode only once the holder's
   disc has left it and its course no longer claims it), then requests are recorded, stale
   ones expire and what can be granted is granted, oldest first, all or nothing; then, for the
   next list, NEED for the unheld quadrants each robot's look-ahead claims (or the interlock
   stopped it at) and LEFT for the held quadrants it no longer claims (:meth:`claims`);
2. without productions (controllers outside the production system, which cannot post
   REQUEST and UNLOCK: :meth:`~mrcps.sim.simulation.Simulation.drive`), it acts for the
   robots: it requests what the interlock stopped them at and releases what their disc left.

The safety interlock itself is :meth:`LockSupervisor.interlock`: moving along the course into
a quadrant the robot does not hold is refused.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from mrcps.errors import CheckpointError
from mrcps.mrc.commands import Command
from mrcps.mrc.robot import RobotState
from mrcps.sim._state_checks import LOOSE, Bounds, array_data, check_int, check_list, field, from_array, pairs_of
from mrcps.sim.locks import GRANT, LEFT, NEED, REQUEST, UNLOCK, LockManager, SupervisorCodec
from mrcps.sim.world import WorldConfig

if TYPE_CHECKING:
    from mrcps.mrc.system import MRCSystem
    from mrcps.sim.camera import Cameras
    from mrcps.sim.motion import Physics

__all__ = ["FAN", "INTERLOCK", "Claims", "LockSupervisor"]

#: rays of the supervisor's look-ahead fan on each side of a robot's course
FAN = 3
#: the mark that ends the reason of a MOVE or FAST the safety interlock refused
INTERLOCK = "interlock"
#: every robot's claim: ``(robot, cells, valid, k)`` (:meth:`LockSupervisor.claims`)
Claims = tuple[np.ndarray, np.ndarray, np.ndarray, int]


class LockSupervisor:
    """The quadrant-lock protocol (a table only with the scenario's ``locks``: else it does nothing).

    Args:
        cfg: the world.
        physics: the bodies (each robot starts holding the quadrants its disc overlaps).
        mrc: the multi-robot system (its robots' states; what they will post, for the look-ahead).
        cameras: the cameras (the camera messages the next list will hold, for the look-ahead).
        codec: the supervisor's codec (with locks).
    """

    #: the snapshot's keys (:meth:`snapshot`)
    KEYS: ClassVar[tuple[str, ...]] = ("locks", "need", "left", "fresh", "blocked")
    _CONFIG: ClassVar[tuple[str, ...]] = ("cfg", "n", "physics", "mrc", "cameras", "codec")

    def __init__(
        self, cfg: WorldConfig, physics: Physics, mrc: MRCSystem, cameras: Cameras, codec: SupervisorCodec | None
    ) -> None:
        self.cfg, self.physics, self.mrc, self.cameras, self.codec = cfg, physics, mrc, cameras, codec
        self.n = len(physics.bodies)
        #: the lock table (``None`` without locks)
        self.locks: LockManager | None = None
        if cfg.locks:
            self.locks = LockManager(cfg.quadrants, cfg.lock_grace)
            b = physics.bodies
            cells, over = cfg.overlaps(b.x, b.y, b.radius)
            for j in range(1, self.n + 1):
                self.locks.take(j, cells[j - 1][over[j - 1]].tolist())
        self._blocked: dict[int, frozenset[int]] = {}
        self._fresh = np.zeros(cfg.quadrants if cfg.locks else 0, dtype=bool)
        #: the next NEED and LEFT notices, as (robot, quadrant) rows
        self._need = np.zeros((0, 2), dtype=np.int64)
        self._left = np.zeros((0, 2), dtype=np.int64)

    @property
    def holder(self) -> np.ndarray | None:
        """Each quadrant's holder (0: free), or ``None`` without locks."""
        return self.locks.holder if self.locks is not None else None

    def interlock(self, robot: int, state: RobotState) -> str | None:
        """The safety interlock: with locks, moving along the course into a quadrant the robot does not hold is refused.

        With correct lock productions this never happens (the robot halts and requests first);
        each refusal counts as an ``interlock_refusals``. In ``motion`` mode the quadrants the
        disc is in now must be held too (a halted robot may have yielded them).
        """
        if self.locks is None:
            return None
        b, cfg = self.physics.bodies, self.cfg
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

    def stopped(self, blocked: Mapping[int, frozenset[int]]) -> None:
        """Robots the interlock stopped while moving, with the quadrants each needed."""
        self._blocked.update(blocked)

    def messages(self) -> list[np.ndarray]:
        """The next list's NEED (by robot, quadrant), GRANT for every fresh grant, then LEFT (by robot, quadrant)."""
        if self.locks is None or self.codec is None:
            return []
        need, left, codec = self._need, self._left, self.codec
        fresh = np.flatnonzero(self._fresh)
        self._fresh[:] = False
        return [
            codec.encode(need[:, 0], np.full(len(need), NEED), need[:, 1]),
            codec.encode(self.locks.holder[fresh], np.full(len(fresh), GRANT), fresh),
            codec.encode(left[:, 0], np.full(len(left), LEFT), left[:, 1]),
        ]

    def step(self, step: int, values: list[int] | None) -> list[int]:
        """Run the protocol on list ``step``: its messages ``values`` (``None``: the robots have no
        productions, the supervisor acts for them). Returns the robots left waiting for a grant."""
        locks = self.locks
        if locks is None:
            return []
        if values is None:  # no productions to post REQUEST and UNLOCK: request and release for them
            for j, need in sorted(self._blocked.items()):
                locks.request(j, need, step)
            self._blocked = {}
            b = self.physics.bodies
            cells, over = self.cfg.overlaps(b.x, b.y, b.radius)
            locks.settle(cells, over, step)
            self._grant(step)
            return []
        assert self.codec is not None
        claims = self.claims()
        senders, quadrants = self.codec.requests(values, UNLOCK)
        if len(senders):
            self.unlock(senders, quadrants, claims)
        senders, quadrants = self.codec.requests(values, REQUEST)
        if len(senders):
            order = np.lexsort((quadrants, senders))
            senders, quadrants = senders[order], quadrants[order]
            cuts = np.flatnonzero(np.diff(senders)) + 1
            for s, qs in zip(np.split(senders, cuts), np.split(quadrants, cuts), strict=True):
                locks.request(int(s[0]), qs.tolist(), step)
        self._grant(step)
        self._notices(step, claims)
        return locks.waiting()

    def _grant(self, step: int) -> None:
        assert self.locks is not None
        self.locks.expire(step)
        for _robot, qs in self.locks.grant(step):
            self._fresh[sorted(qs)] = True

    def unlock(self, senders: np.ndarray, quadrants: np.ndarray, claims: Claims) -> None:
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

    def claims(self) -> Claims:
        """Every robot's claim: the quadrants its disc overlaps now and ahead of it.

        Ahead is the fan of courses within the vision cone (``cone_half_angle`` either side
        of the course, every 15°: where an ALIGN on what the camera sees can turn it), out to
        :attr:`~mrcps.sim.world.WorldConfig.lock_lookahead` steps at the fast speed, in
        sub-steps of half a radius: what the robot could cover before a HALT posted in answer
        to a NEED reaches it. A robot whose course a TURN, LEFT or RIGHT on one of the next two
        lists will change also claims the fan around each course it will take
        (:meth:`turned_courses`), so that the HALT its productions post in answer to the NEED
        comes no later than the motion along the new course. Returns ``(robot, cells, valid,
        k)``, the first three of shape ``(n, K)`` (robot indices from 1); the first ``k``
        columns are the disc where it is.
        """
        course = np.fromiter((s.state.course for s in self.mrc.robots), np.float64, self.n)
        cells, valid, k = self.fan(course)
        parts, masks = [cells], [valid]
        for turned, courses in self.turned_courses():
            after = course.copy()
            after[turned - 1] = courses
            more, more_valid, _ = self.fan(after)
            mask = np.zeros(self.n, dtype=bool)
            mask[turned - 1] = True
            parts.append(more[:, k:])
            masks.append(more_valid[:, k:] & mask[:, None])
        cells, valid = np.concatenate(parts, axis=1), np.concatenate(masks, axis=1)
        robot = np.broadcast_to(np.arange(1, self.n + 1)[:, None], cells.shape)
        return robot, cells, valid, k

    def fan(self, course_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """The quadrants each robot's disc overlaps now and along the fan around ``course_deg``:
        ``(cells, valid, k)``, the disc where it is in the first ``k`` columns."""
        b, cfg, r = self.physics.bodies, self.cfg, self.physics.bodies.radius
        d = np.arange(1, math.ceil(cfg.lookahead_samples) + 1) * (r / 2)
        fan = np.radians(np.linspace(-cfg.cone_half_angle, cfg.cone_half_angle, 2 * FAN + 1))
        rays = (np.radians(course_deg)[:, None] + fan[None, :])[:, :, None]  # (n, rays, 1)
        x = np.clip(b.x[:, None, None] + d * np.cos(rays), r, cfg.width - r).reshape(self.n, -1)
        y = np.clip(b.y[:, None, None] + d * np.sin(rays), r, cfg.height - r).reshape(self.n, -1)
        x, y = np.concatenate([b.x[:, None], x], axis=1), np.concatenate([b.y[:, None], y], axis=1)
        cells, valid = cfg.overlaps(x.ravel(), y.ravel(), r)
        k = cells.shape[1]
        return cells.reshape(self.n, -1), valid.reshape(self.n, -1), k

    def turned_courses(self) -> list[tuple[np.ndarray, np.ndarray]]:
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
        camera = self.cameras.image().messages(mrc.layout, self.cfg)[1].tolist()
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

    def _notices(self, step: int, claims: Claims) -> None:
        """NEED and LEFT for the next list, from the robots' ``claims`` and the lock table."""
        assert self.locks is not None
        locks = self.locks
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
        if self.cfg.lock_mode == "motion":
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

    # --- state ---------------------------------------------------------------------------------

    def snapshot(self) -> dict[str, Any]:
        """What changes during a run, as JSON data: the lock table and the pending notices."""
        return {
            "locks": self.locks.snapshot() if self.locks is not None else None,
            "need": array_data(self._need),
            "left": array_data(self._left),
            "fresh": array_data(self._fresh),
            "blocked": [[j, sorted(q)] for j, q in sorted(self._blocked.items())],
        }

    def restore(self, data: dict[str, Any], bounds: Bounds = LOOSE) -> None:
        """Write :meth:`snapshot`'s data back (robots ``1..r``, quadrants ``0..q-1``, steps within ``bounds``).

        Raises:
            CheckpointError: a field that is missing, of another type, dtype or shape, or out of range.
        """
        n, q = self.n, self.cfg.quadrants
        self._fresh = from_array(field(data, "fresh", "sim"), self._fresh, "sim.fresh")
        self._need = pairs_of(field(data, "need", "sim"), self._need, "sim.need", n, q)
        self._left = pairs_of(field(data, "left", "sim"), self._left, "sim.left", n, q)
        self._blocked = {}
        for entry in check_list(field(data, "blocked", "sim"), "sim.blocked", n, "[robot, [quadrants…]] entries"):
            if not (isinstance(entry, list) and len(entry) == 2 and isinstance(entry[1], list)):
                raise CheckpointError("sim.blocked: expected [robot, [quadrants…]] entries")
            j = check_int(entry[0], "sim.blocked", 1, n)
            if j in self._blocked:
                raise CheckpointError(f"sim.blocked: robot {j} repeats")
            qs = check_list(entry[1], f"sim.blocked[{j}]", q, "quadrants")
            self._blocked[j] = frozenset(check_int(x, f"sim.blocked[{j}]", 0, q - 1) for x in qs)
        value = field(data, "locks", "sim")
        if (self.locks is None) != (value is None):
            raise CheckpointError("sim.locks: the scenario's locks and the checkpoint's differ")
        if self.locks is not None:
            self.locks.restore(value, n, bounds)

"""Quadrant Lock and Unlock on the global message list (paper §V, future item 1; tags §3.2).

"Divide the environment into quadrants, and use the global message list to Lock and
Unlock these quadrants so that only one robot would be permitted to be in motion in any
quadrant." The system supervisor keeps the lock table; every request, grant and release is a
message on the shared list, posted by the supervisor or by a robot's lock productions
(``examples/locks-4x4.prs``, :func:`lock_productions`), so a trace shows the whole protocol.

**Messages.** The supervisor's are addressed global messages (:class:`~mrcps.mrc.tags.TagLayout`):
the ``0…0`` global tag, the addressee's primary tag, then the content: a 2-bit type and the
quadrant number, padded with 0s. A robot's are posted in its posted-global segment addressed
to the supervisor (0), with the same content layout.

==========  =====  ==========  ===========================================================
message     type   posted by   when
==========  =====  ==========  ===========================================================
MOTION      ``00``  supervisor  the motion detector: "you are moving in quadrant q"
NEED        ``01``  supervisor  q lies ahead of the robot (look-ahead) and it does not hold q
GRANT       ``10``  supervisor  the step after q was granted to the robot
LEFT        ``11``  supervisor  the robot holds q but no longer needs it (or must yield it)
REQUEST     ``11``  robot       Lock: on NEED q (renewed every step while NEED is posted)
UNLOCK      ``10``  robot       Unlock: on LEFT q
==========  =====  ==========  ===========================================================

The robot's productions: on any NEED, HALT (``10000``); on NEED q, REQUEST q; on any GRANT,
move fast again (``10011``); on LEFT q, UNLOCK q. The supervisor releases a quadrant *only* on
its holder's UNLOCK, never by itself. :class:`SupervisorCodec` encodes and decodes these
messages as ints, vectorised; :func:`needed_payload` is the payload they need. Lock messages,
and only they, are *protected* (:meth:`SupervisorCodec.protected`): when the list overflows,
capacity selection keeps them first (the supervisor's, then the robots', a fair share per robot),
while the motion detector's reports and robots' other global postings compete for what is left.
They still count against ``m``: protected messages beyond the capacity, or beyond a robot's
share, are dropped like any other (:class:`~mrcps.mrc.system.MRCSystem`, ``protect``).

**Look-ahead.** After the world moved, the supervisor looks ahead of every robot: its disc
where it is and along every course in its vision cone (where an ALIGN can turn it), out to
``lock_lookahead`` steps at the fast speed. A quadrant in that claim that the robot does not
hold is posted as NEED, so the robot halts and asks *before* it gets there; a held quadrant
outside the claim, that the robot's disc has left (or never entered within ``lock_grace``
steps of the grant), is posted as LEFT.

**Two modes** (``[world] lock_mode``):

* ``"occupancy"`` (the default): a robot must hold every quadrant its disc overlaps. The
  supervisor ignores an UNLOCK of a quadrant the disc is in.

  - *Invariant.* A robot's disc lies inside the union of the (closed) quadrants it holds: it
    holds the quadrants it starts in, and the world's **safety interlock** moves a robot only
    in sub-steps of at most half its radius while the disc stays inside held quadrants,
    halting it at the boundary otherwise, and refuses MOVE or FAST into an unheld quadrant.
  - *Mutual exclusion.* Each quadrant has at most one holder.
  - *No collision.* Two discs lie in unions of different closed quadrants, whose interiors
    are disjoint: their centres are never closer than the sum of their radii.

* ``"motion"`` (the paper's rule): only a *moving* robot must hold the quadrants its disc
  overlaps. When a waiting request wants a quadrant held by a halted robot, the supervisor
  posts LEFT to that robot, whose productions UNLOCK it (accepted although its disc is there).
  Only one moving robot is ever in a quadrant, but a moving robot can run into a halted one.

The interlock stays as a safety net; each use is counted (``interlock_refusals``). With the
lock productions it is rarely needed (README, "Quadrant locks"): the remaining uses are the
Clyde program's flight from a close elephant, a TURN of 180° followed by FAST on the very next
list, which is as fast as the supervisor's NEED → HALT.

* **No deadlock** (all-or-nothing acquisition): a request for several quadrants is granted
  whole or not at all, and requests not renewed expire; a halted robot keeps turning (Clyde's
  ``turn_after_halt``), so its look-ahead, and with it its request, moves on.
* **No starvation** (FIFO with ageing): requests are served in the order they were first
  made (a request renewed every step keeps its place); a quadrant that an older request
  wants is reserved for it, so later requests cannot overtake it.

The lock table keeps each quadrant's holder in a numpy array. For controllers outside the
production system (:meth:`~mrcps.sim.simulation.Simulation.drive`, the PettingZoo adapter),
which cannot post REQUEST and UNLOCK, the supervisor acts for them: it requests what the
interlock stopped them at and releases what their disc left (:meth:`LockManager.settle`). The
protocol itself, run each step, is :class:`~mrcps.sim.lock_supervisor.LockSupervisor`.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from mrcps.bits import mask_value
from mrcps.errors import CheckpointError, ConfigError
from mrcps.mrc.tags import TagLayout
from mrcps.sim._state_checks import LOOSE, Bounds, array_data, check_int, check_list, from_array

__all__ = [
    "GRANT",
    "LEFT",
    "LOCK_MODES",
    "MOTION",
    "NEED",
    "REQUEST",
    "UNLOCK",
    "LockManager",
    "Request",
    "SupervisorCodec",
    "lock_productions",
    "needed_payload",
    "quadrant_bits",
]

#: content types of the supervisor's addressed global messages
MOTION, NEED, GRANT, LEFT = 0b00, 0b01, 0b10, 0b11
#: content types of a robot's lock messages to the supervisor: Lock (request) and Unlock
REQUEST, UNLOCK = 0b11, 0b10
#: what a quadrant's lock guards: every robot in it (``occupancy``) or only a moving one (``motion``)
LOCK_MODES = ("occupancy", "motion")


def quadrant_bits(quadrants: int) -> int:
    """Bits that number ``quadrants`` quadrants (at least 1)."""
    return max(1, (quadrants - 1).bit_length())


def needed_payload(quadrants: int, robots: int) -> int:
    """Payload bits the supervisor's global messages need: addressee tag, type, quadrant."""
    return max(1, robots.bit_length()) + 2 + quadrant_bits(quadrants)


def lock_productions(quadrants: int) -> str:
    """The lock productions for ``quadrants`` quadrants, as rule-file text (``examples/locks-4x4.prs`` for 16).

    On NEED halt and Lock (REQUEST) the quadrant; on GRANT move fast again; on LEFT Unlock it.

    Examples:
        >>> print(lock_productions(2).splitlines()[3])
        lock_q00: @0>self:01_0 / @self>0:11_0
    """
    b = quadrant_bits(quadrants)
    stars = "*" * b
    lines = ["width 5", f"halt_on_need: @0>self:01_{stars} / 10000", f"resume: @0>self:10_{stars} / 10011"]
    lines += [f"lock_q{q:02d}: @0>self:01_{q:0{b}b} / @self>0:11_{q:0{b}b}" for q in range(quadrants)]
    lines += [f"unlock_q{q:02d}: @0>self:11_{q:0{b}b} / @self>0:10_{q:0{b}b}" for q in range(quadrants)]
    return "\n".join(lines) + "\n"


class SupervisorCodec:
    """The supervisor's addressed global messages and robots' requests, as ints.

    Args:
        layout: the system's tag layout.
        quadrants: how many quadrants there are.

    Raises:
        ConfigError: the payload has no room for addressee, type and quadrant.
    """

    def __init__(self, layout: TagLayout, quadrants: int) -> None:
        self.layout = layout
        self.quadrants = quadrants
        self.qbits = quadrant_bits(quadrants)
        c = layout.content_bits
        if c < 2 + self.qbits:
            raise ConfigError(
                f"supervisor messages need a payload of {needed_payload(quadrants, layout.robots)} bits, "
                f"got {layout.payload}"
            )
        self.type_shift = c - 2
        self.q_shift = c - 2 - self.qbits
        self.dtype: type = layout.dtype

    def content(self, kind: int, quadrant: int) -> str:
        """The content bits of a message of type ``kind`` about ``quadrant`` (as :meth:`TagLayout.addressed` takes)."""
        bits = format(kind, "02b") + format(quadrant, f"0{self.qbits}b")
        return bits.ljust(self.layout.content_bits, "0")

    def pattern(self, kind: int) -> str:
        """The pattern of every supervisor message of type ``kind``."""
        return self.layout.addressed(0, None, self._typed(kind))

    def robot_pattern(self, kind: int) -> str:
        """The pattern of every robot's message of type ``kind`` to the supervisor."""
        return self.layout.addressed(None, 0, self._typed(kind))

    def _typed(self, kind: int) -> str:
        """The content pattern of every message of type ``kind`` (any quadrant)."""
        return format(kind, "02b").ljust(self.layout.content_bits, "*")

    @property
    def request_pattern(self) -> str:
        """The pattern of every robot's lock request."""
        return self.robot_pattern(REQUEST)

    def protected(self) -> list[str]:
        """The lock protocol's own messages, which capacity selection keeps first (within ``m``)."""
        sup = [self.pattern(k) for k in (NEED, GRANT, LEFT)]
        return [*sup, self.robot_pattern(REQUEST), self.robot_pattern(UNLOCK)]

    def encode(self, addressee: np.ndarray, kind: np.ndarray, quadrant: np.ndarray) -> np.ndarray:
        """Supervisor messages to ``addressee`` of type ``kind`` about ``quadrant`` (elementwise), as ints."""
        dt = self.dtype
        content = (np.asarray(kind).astype(dt) << self.type_shift) | (np.asarray(quadrant).astype(dt) << self.q_shift)
        return self.layout.encode_addressed_many(0, addressee, content)

    def decode(self, messages: np.ndarray | Sequence[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The inverse of :meth:`encode` (and of a robot's request, addressee 0): each message's ``(addressee,
        kind, quadrant)``, as ``int64``; the parts are not checked (a quadrant may be past the last one).

        Examples:
            >>> codec = SupervisorCodec(TagLayout(robots=3, payload=6), quadrants=4)
            >>> to, kind, q = codec.decode(codec.encode(np.array([2]), np.array([GRANT]), np.array([3])))
            >>> (int(to[0]), int(kind[0]) == GRANT, int(q[0]))
            (2, True, 3)
        """
        m: np.ndarray = np.asarray(messages, dtype=self.dtype)
        p = self.layout.payloads_of(m)
        kind, quadrant = (p >> self.type_shift) & 3, (p >> self.q_shift) & ((1 << self.qbits) - 1)
        return self.layout.addressees_of(m), np.asarray(kind, dtype=np.int64), np.asarray(quadrant, dtype=np.int64)

    def requests(self, values: list[int], kind: int = REQUEST) -> tuple[np.ndarray, np.ndarray]:
        """The robots' lock messages of type ``kind`` among ``values``: ``(senders, quadrants)``.

        Only real robots and quadrants; ``kind`` is :data:`REQUEST` (Lock) or :data:`UNLOCK`.
        """
        if not values:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        v: np.ndarray = np.array(values, dtype=self.dtype)
        mask, value = mask_value(self.robot_pattern(kind))
        v = v[(v & mask) == value]
        sender = self.layout.robots_of(v)
        q = ((self.layout.payloads_of(v) >> self.q_shift) & ((1 << self.qbits) - 1)).astype(np.int64)
        ok = (sender >= 1) & (sender <= self.layout.robots) & (q < self.quadrants)
        return sender[ok], q[ok]


@dataclass
class Request:
    """A pending all-or-nothing request."""

    robot: int
    quadrants: frozenset[int]
    since: int
    renewed: int


class LockManager:
    """The supervisor's lock table.

    ``holder[q]`` is the robot holding quadrant ``q`` (0: free).

    Args:
        quadrants: how many quadrants there are.
        grace: steps a robot keeps a granted quadrant it has not entered.
    """

    ENTERED = -(10**9)
    #: fixed by the world: not part of a snapshot
    _CONFIG: ClassVar[tuple[str, ...]] = ("quadrants", "grace")

    def __init__(self, quadrants: int, grace: int = 8) -> None:
        self.quadrants = quadrants
        self.grace = grace
        self.holder = np.zeros(quadrants, dtype=np.int64)
        self.granted_at = np.zeros(quadrants, dtype=np.int64)
        self.pending: list[Request] = []
        self.grants = 0

    def snapshot(self) -> dict[str, Any]:
        """The lock table as JSON data: ``{holder, granted_at, grants, pending}``."""
        return {
            "holder": array_data(self.holder),
            "granted_at": array_data(self.granted_at),
            "grants": self.grants,
            "pending": [[r.robot, sorted(r.quadrants), r.since, r.renewed] for r in self.pending],
        }

    def restore(self, value: Any, robots: int, bounds: Bounds = LOOSE) -> None:
        """Write :meth:`snapshot`'s data back (holders ``0..robots``, steps within ``bounds``).

        Raises:
            CheckpointError: a field that is missing, of another type, dtype or shape, or out of range.
        """
        n, q, step = robots, self.quadrants, bounds.step
        if not isinstance(value, dict) or set(value) != {"holder", "granted_at", "grants", "pending"}:
            raise CheckpointError("sim.locks: expected an object {holder, granted_at, grants, pending}")
        self.holder = from_array(value["holder"], self.holder, "sim.locks.holder", lo=0, hi=n)
        granted = from_array(value["granted_at"], self.granted_at, "sim.locks.granted_at", lo=self.ENTERED, hi=step)
        if ((granted < 0) & (granted != self.ENTERED)).any():
            raise CheckpointError(f"sim.locks.granted_at: expected steps 0..{step:,} or {self.ENTERED:,} (entered)")
        self.granted_at = granted
        self.grants = check_int(value["grants"], "sim.locks.grants", 0, bounds.count * q)
        out, seen = [], set()
        for r in check_list(value["pending"], "sim.locks.pending", n, "requests"):
            if not (isinstance(r, list) and len(r) == 4 and isinstance(r[1], list)):
                raise CheckpointError("sim.locks.pending: expected [robot, [quadrants…], since, renewed] entries")
            robot = check_int(r[0], "sim.locks.pending: robot", 1, n)
            if robot in seen:
                raise CheckpointError(f"sim.locks.pending: robot {robot} requests twice")
            seen.add(robot)
            since = check_int(r[2], "sim.locks.pending: since", 0, step)
            renewed = check_int(r[3], "sim.locks.pending: renewed", since, step)
            qs = check_list(r[1], "sim.locks.pending: quadrants", q, "quadrants")
            wanted = frozenset(check_int(x, "sim.locks.pending: quadrant", 0, q - 1) for x in qs)
            out.append(Request(robot, wanted, since, renewed))
        self.pending = out

    def held(self, robot: int) -> frozenset[int]:
        """The quadrants ``robot`` holds."""
        return frozenset(np.flatnonzero(self.holder == robot).tolist())

    def holders(self) -> dict[int, int]:
        """Quadrant → holder, for every held quadrant."""
        qs = np.flatnonzero(self.holder)
        return dict(zip(qs.tolist(), self.holder[qs].tolist(), strict=True))

    def take(self, robot: int, quadrants: Iterable[int], step: int = 0) -> None:
        """Give free quadrants to a robot outright (its starting quadrants).

        Raises:
            ValueError: a quadrant is held by another robot.
        """
        for q in quadrants:
            if self.holder[q] not in (0, robot):
                raise ValueError(f"quadrant {q} is already held by robot {self.holder[q]}")
            self.holder[q] = robot
            self.granted_at[q] = step

    def request(self, robot: int, quadrants: Iterable[int], step: int) -> None:
        """Record (or renew) ``robot``'s request for ``quadrants`` (those it holds are ignored)."""
        wanted = frozenset(q for q in quadrants if self.holder[q] != robot)
        if not wanted:
            return
        for req in self.pending:
            if req.robot == robot:
                req.quadrants = wanted  # the robot may now need other quadrants: same place in line
                req.renewed = step
                return
        self.pending.append(Request(robot, wanted, step, step))

    def expire(self, step: int) -> None:
        """Forget requests not renewed at ``step``."""
        self.pending = [r for r in self.pending if r.renewed >= step]

    def grant(self, step: int) -> list[tuple[int, frozenset[int]]]:
        """Grant what can be granted, oldest request first, all or nothing."""
        reserved: set[int] = set()
        granted = []
        keep = []
        for req in sorted(self.pending, key=lambda r: (r.since, r.robot)):
            qs = sorted(req.quadrants)
            if not self.holder[qs].any() and not (req.quadrants & reserved):
                self.holder[qs] = req.robot
                self.granted_at[qs] = step
                granted.append((req.robot, req.quadrants))
                self.grants += 1
            else:
                reserved |= req.quadrants
                keep.append(req)
        self.pending = keep
        return granted

    def unlock(self, robot: int, quadrant: int) -> bool:
        """Release ``quadrant`` on ``robot``'s Unlock; whether it held it (another's Unlock changes nothing)."""
        if not 0 <= quadrant < self.quadrants or self.holder[quadrant] != robot:
            return False
        self.holder[quadrant] = 0
        return True

    def waiting(self) -> list[int]:
        """The robots with a pending request, in robot order."""
        return sorted({r.robot for r in self.pending})

    def release_unoccupied(self, robot: int, occupied: frozenset[int], step: int) -> list[int]:
        """Release the quadrants ``robot`` holds but no longer overlaps (after the grace period)."""
        released = []
        for q in sorted(self.held(robot) - occupied):
            if step - self.granted_at[q] >= self.grace:
                self.holder[q] = 0
                released.append(q)
        return released

    def entered(self, robot: int, occupied: frozenset[int]) -> None:
        """Mark the held quadrants ``robot`` now overlaps as entered: leaving them releases at once."""
        for q in occupied:
            if self.holder[q] == robot:
                self.granted_at[q] = self.ENTERED

    def settle(self, cells: np.ndarray, overlapped: np.ndarray, step: int) -> None:
        """:meth:`entered` then :meth:`release_unoccupied` for every robot at once.

        Args:
            cells: from :meth:`~mrcps.sim.world.WorldConfig.overlaps` for all robots
                (row ``j - 1`` is robot ``j``).
            overlapped: likewise.
            step: the step number.
        """
        robots = np.broadcast_to(np.arange(1, len(cells) + 1)[:, None], cells.shape)
        q = cells[overlapped]
        mine = self.holder[q] == robots[overlapped]
        inside = np.zeros(self.quadrants, dtype=bool)
        inside[q[mine]] = True
        self.granted_at[inside] = self.ENTERED
        free = (self.holder != 0) & ~inside & (step - self.granted_at >= self.grace)
        self.holder[free] = 0

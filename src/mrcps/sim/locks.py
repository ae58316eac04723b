"""Quadrant locks arbitrated by the system supervisor (paper §V, future item 1).

"Divide the environment into quadrants, and use the global message list to Lock and
Unlock these quadrants so that only one robot would be permitted to be in motion in any
quadrant." Here a robot must hold the lock of *every* quadrant its body overlaps, which
is stronger, and is what makes collisions impossible:

* **Invariant.** A robot's disc lies inside the union of the (closed) quadrants it holds.
  It holds the quadrants it starts in; the world moves a robot only in sub-steps of at
  most half its radius and only while the disc stays inside held quadrants: otherwise the
  robot is halted at the boundary, and MOVE or FAST into an unheld quadrant is refused.
* **Mutual exclusion.** Each quadrant has at most one holder.
* **No collision.** Two robots' discs lie in unions of *different* closed quadrants, whose
  interiors are disjoint, so their centres are at least the sum of their radii apart:
  never closer, which is what a collision is.

The protocol runs on the shared list: a halted robot is told which quadrants it needs
(supervisor NEED messages, addressed to it in the global segment); its lock productions
post REQUEST messages in its posted-global segment; the supervisor grants a request
(GRANT, then HOLD every step while held). Lock messages are *protected*: capacity
selection never drops them.

* **No deadlock** (all-or-nothing acquisition): a request for several quadrants is granted
  whole or not at all, and a robot never waits while moving: a blocked robot is halted
  and keeps only the quadrants its body overlaps, so a robot waiting for a quadrant
  holds nothing that the quadrant's holder needs in order to leave it.
* **No starvation** (FIFO with ageing): requests are served in the order they were first
  made (a request renewed every step keeps its place); a quadrant that an older request
  wants is reserved for it, so later requests cannot overtake it.
* **Release.** A robot releases a quadrant as soon as its body no longer overlaps it;
  a granted quadrant it has not entered yet is kept for ``grace`` steps.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

__all__ = ["LockManager", "Request"]


@dataclass
class Request:
    """A pending all-or-nothing request."""

    robot: int
    quadrants: frozenset[int]
    since: int
    renewed: int


class LockManager:
    """The supervisor's lock table.

    Args:
        quadrants: how many quadrants there are.
        grace: steps a robot keeps a granted quadrant it has not entered.
    """

    def __init__(self, quadrants: int, grace: int = 8) -> None:
        self.quadrants = quadrants
        self.grace = grace
        self.holder: dict[int, int] = {}
        self.granted_at: dict[int, int] = {}
        self.pending: list[Request] = []
        self.grants = 0

    def held(self, robot: int) -> frozenset[int]:
        """The quadrants ``robot`` holds."""
        return frozenset(q for q, r in self.holder.items() if r == robot)

    def take(self, robot: int, quadrants: Iterable[int], step: int = 0) -> None:
        """Give free quadrants to a robot outright (its starting quadrants).

        Raises:
            ValueError: a quadrant is held by another robot.
        """
        for q in quadrants:
            if self.holder.get(q, robot) != robot:
                raise ValueError(f"quadrant {q} is already held by robot {self.holder[q]}")
            self.holder[q] = robot
            self.granted_at[q] = step

    def request(self, robot: int, quadrants: Iterable[int], step: int) -> None:
        """Record (or renew) ``robot``'s request for ``quadrants`` (those it holds are ignored)."""
        wanted = frozenset(quadrants) - self.held(robot)
        if not wanted:
            return
        for req in self.pending:
            if req.robot == robot:
                if req.quadrants != wanted:
                    req.quadrants = wanted  # the robot now needs other quadrants: same place in line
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
            free = all(q not in self.holder for q in req.quadrants)
            if free and not (req.quadrants & reserved):
                for q in req.quadrants:
                    self.holder[q] = req.robot
                    self.granted_at[q] = step
                granted.append((req.robot, req.quadrants))
                self.grants += 1
            else:
                reserved |= req.quadrants
                keep.append(req)
        self.pending = keep
        return granted

    def release_unoccupied(self, robot: int, occupied: frozenset[int], step: int) -> list[int]:
        """Release the quadrants ``robot`` holds but no longer overlaps (after the grace period)."""
        released = []
        for q in sorted(self.held(robot) - occupied):
            if step - self.granted_at.get(q, step) >= self.grace:
                del self.holder[q]
                released.append(q)
        return released

    def entered(self, robot: int, occupied: frozenset[int]) -> None:
        """Mark the held quadrants ``robot`` now overlaps as entered: leaving them releases at once."""
        for q in occupied:
            if self.holder.get(q) == robot:
                self.granted_at[q] = -(10**9)

"""What the multi-robot list keeps when it overflows its capacity ``m`` (§3.1, §3.4).

**Protected** messages (the lock protocol's, say) are kept first, but they count against ``m``:
the outside world's protected messages come first, then the robots', dealt round-robin from
robot ``step mod r`` (so that no robot is always last), at most ``share`` of them per robot;
the rest compete like any other message, under the selection policy, optionally with per-robot
fairness (:func:`mrcps.selection.select_fair`). :class:`Overflow` is the
:data:`~mrcps.system.Choose` of :class:`~mrcps.mrc.system.MRCSystem`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mrcps.production import Condition
from mrcps.selection import Candidate, Selection, deal_round_robin, select, select_fair

__all__ = ["Overflow"]


class Overflow:
    """Over-capacity selection with protected messages, for ``robots`` robots.

    Args:
        robots: r.
        width: the message width.
        protect: patterns of the protected messages.
        share: at most this many of one robot's protected messages are kept first (``None``: no bound).
    """

    def __init__(self, robots: int, width: int, protect: Sequence[str], share: int | None) -> None:
        self.robots, self.width, self.share = robots, width, share
        self.patterns = [(c.mask, c.value) for c in map(Condition, protect)]

    def choose(
        self,
        external: list[int],
        cands: list[Candidate],
        capacity: int,
        *,
        policy: str,
        rng: np.random.Generator,
        external_first: bool,
        fair: bool,
        step: int,
    ) -> Selection:
        """The new list of step ``step`` from ``external`` and ``cands`` (each candidate's ``group``
        its robot, 0-based): protected messages first, then the policy's choice, fair or not."""
        keep: list[int] = []
        if self.patterns:
            keep = self._keep_protected(external, cands, capacity, step)
            if keep:
                taken = set(keep)
                external = [m for m in external if m not in taken]
                cands = [c for c in cands if c.message not in taken]
                capacity -= len(keep)
        if capacity == 0:
            chosen = Selection([], [*external, *dict.fromkeys(c.message for c in cands)], False)
        elif fair:
            groups: list[list[Candidate]] = [[] for _ in range(self.robots)]
            for c in cands:
                groups[c.group].append(c)
            chosen = select_fair(external, groups, capacity, policy, rng, external_first=external_first, start=step)
        else:
            chosen = select(external, cands, capacity, policy, rng, external_first=external_first)
        return Selection([*keep, *chosen.kept], chosen.dropped, chosen.drew_random)

    def _keep_protected(self, external: list[int], cands: list[Candidate], capacity: int, step: int) -> list[int]:
        """The protected messages kept first: the outside world's (the supervisor's), then the robots',
        dealt round-robin from robot ``step % r``, at most ``share`` each, all within ``capacity``."""
        keep = [m for m, p in zip(external, self.protected(external), strict=True) if p][:capacity]
        share = self.share if self.share is not None else capacity
        queues: list[list[int]] = [[] for _ in range(self.robots)]
        for c, p in zip(cands, self.protected([c.message for c in cands]), strict=True):
            if p and len(queues[c.group]) < share:
                queues[c.group].append(c.message)
        deal_round_robin(queues, capacity, step, keep, set(keep))
        return keep

    def protected(self, messages: list[int]) -> list[bool]:
        """Whether each message is protected, for all at once."""
        if not messages:
            return []
        if self.width <= 64:
            values = np.array(messages, dtype=np.uint64)
            hit = np.zeros(len(values), dtype=np.bool_)
            for mask, value in self.patterns:
                hit |= (values & np.uint64(mask)) == np.uint64(value)
            return [bool(h) for h in hit.tolist()]
        return [any(m & mask == value for mask, value in self.patterns) for m in messages]

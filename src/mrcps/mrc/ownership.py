"""The ownership table applied where productions and candidates enter the multi-robot system.

Who may write each segment is :data:`~mrcps.mrc.tags.SEGMENT_WRITERS` (asked through
:meth:`~mrcps.mrc.tags.TagLayout.writable` and worded by :meth:`~mrcps.mrc.tags.TagLayout.refusal`):
every (re)load of a system refuses a production acting in a segment its robot may not write
(:func:`refuse_unowned`), and every step made from candidates posted elsewhere refuses a
candidate in such a segment (:func:`owned_candidates`), all at once with arrays up to 64 bits.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mrcps.errors import ConfigError
from mrcps.mrc.tags import TagLayout
from mrcps.production import ProductionSet
from mrcps.selection import Candidate, CandidateColumns, best_per_message

__all__ = ["owned_candidates", "refuse_unowned"]


def refuse_unowned(layout: TagLayout, productions: ProductionSet, robots: np.ndarray) -> None:
    """Refuse a production whose action lies in a segment its robot may not write (the ownership
    table, :data:`~mrcps.mrc.tags.SEGMENT_WRITERS`), all productions at once. Every (re)load of an
    :class:`MRCSystem` runs it, whatever built the set (the compiler, learning's offspring).

    Args:
        layout: the system's tag layout.
        productions: the productions.
        robots: each production's robot (1…r).

    Raises:
        ConfigError: naming the first such production and the segment.
    """
    if layout.width <= 64:
        actions = np.fromiter((p.action_value for p in productions), dtype=np.uint64, count=len(productions))
        bad = np.flatnonzero(~layout.writable("robot", robots, actions)).tolist()
    else:
        owners = robots.tolist()
        bad = [i for i, p in enumerate(productions) if not layout.may_write("robot", owners[i], p.action_value)]
    if bad:
        p = productions[bad[0]]
        raise ConfigError(f"production {p.label}: {layout.refusal('robot', int(robots[bad[0]]), p.action_value)}")


def owned_candidates(
    layout: TagLayout, cands: CandidateColumns | Sequence[Candidate], policy: str | None, step: int
) -> Sequence[Candidate]:
    """``cands`` (each with its robot's ``group``, 0-based) checked against the ownership table, and
    ranked one per message under ``policy`` (``None``: kept as they are, for a list dealt by robot).

    Args:
        layout: the system's tag layout.
        cands: the candidates.
        policy: the selection policy, or ``None``.
        step: the step they are posted for (named in a refusal).

    Raises:
        ConfigError: naming the first candidate in a segment its robot may not write.
    """
    if layout.width <= 64 and not isinstance(cands, CandidateColumns):
        cands = _columns(cands)
    if isinstance(cands, CandidateColumns):
        owned = layout.writable("robot", cands.group + 1, cands.message)
        if not owned.all():
            i = int(np.argmin(owned))
            _refuse(layout.refusal("robot", int(cands.group[i]) + 1, int(cands.message[i])), step)
        c = cands
        return CandidateColumns(c.message, c.priority, c.strength, c.order, c.group, policy=policy)
    for x in cands:
        _refuse(layout.refusal("robot", x.group + 1, x.message), step)
    return best_per_message(cands, policy) if policy is not None else list(cands)


def _refuse(why: str | None, step: int) -> None:
    if why is not None:
        raise ConfigError(f"refused the postings of step {step}: {why}")


def _columns(cands: Sequence[Candidate]) -> CandidateColumns:
    """Candidate tuples (one-word messages) as columns."""
    return CandidateColumns(
        np.array([c.message for c in cands], dtype=np.uint64),
        np.array([c.priority for c in cands], dtype=np.int64),
        np.array([c.strength for c in cands], dtype=np.float64),
        np.array([c.order for c in cands], dtype=np.uint64),
        np.array([c.group for c in cands], dtype=np.int64),
    )

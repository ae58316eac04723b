"""Internal: routing the message list by segment: which segments each robot's compiled program can match.

A message's segment is its tag, the top ``i + 2`` bits (:mod:`mrcps.mrc.tags`): ``tag = m >> k``
for payload width ``k``. A condition fixes some tag bits (a robot-relative program compiles its
own segments, the global one, posted-global and addressed ones to fixed tags), so the tags it
can match are the ``t`` with ``t & mask == value`` on those bits. A robot's **reads** are the
union over every condition of its set, *negated ones included*: a negated condition holds when
no message matches it, so the robot must see every message that could. Matching a set against
only the messages of its reads therefore gives exactly the productions it satisfies on the
whole list, as long as it knows whether the whole list is empty ("nothing fires on an empty
list", which the routed frame carries as the whole list's count).

Computed once per compiled set (at compile time): a boolean table per robot over the ``4 · 2^i``
tags, so the supervisor selects a batch's messages with one array lookup per step.

Example: robot 1 of 3 reads its own external segment (tag ``0100``) and robot 2's
posted-global one (``1011``), negated:

    >>> from mrcps.mrc.program import parse_program
    >>> from mrcps.mrc.tags import TagLayout
    >>> layout = TagLayout(robots=3, payload=3)
    >>> ps = parse_program("~@2.posted:***, 00*** / 10001\\n").compile(layout, 1)
    >>> reads(ps, layout).nonzero()[0].tolist()
    [4, 11]
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import numpy.typing as npt

from mrcps.mrc.tags import TagLayout
from mrcps.production import ProductionSet

__all__ = ["own_tags", "reads", "tag_count"]


def tag_count(layout: TagLayout) -> int:
    """How many tag values there are: ``2^(i + 2)``."""
    return layout.tag_count


def reads(production_set: ProductionSet, layout: TagLayout) -> npt.NDArray[np.bool_]:
    """Per tag value, whether some condition of ``production_set`` (negated or not) can match a
    message with that tag."""
    count = layout.tag_count
    tags = np.arange(count, dtype=np.int64)
    out = np.zeros(count, dtype=np.bool_)
    seen: set[tuple[int, int]] = set()
    for p in production_set.productions:
        for c in p.conditions:
            key = (int(layout.tags_of(c.mask)), int(layout.tags_of(c.value)))
            if key in seen:
                continue
            seen.add(key)
            out |= (tags & key[0]) == key[1]
    return out


def own_tags(layout: TagLayout, robots: Iterable[int]) -> npt.NDArray[np.bool_]:
    """Per tag value, whether it is one of the segments of ``robots`` (1-based)."""
    out = np.zeros(layout.tag_count, dtype=np.bool_)
    for j in robots:
        tags = layout.robot_tags(j)
        out[tags.start : tags.stop] = True
    return out

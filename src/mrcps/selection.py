"""Selection of the messages that fit the list's capacity (paper §II, step 4).

When more than ``m`` distinct messages compete for the new list, ``m`` are kept by the selection
policy, a strategy of :mod:`mrcps.policies` (one class per policy, in one table):

``priority``
    by the best producing production's priority, then its strength, then file
    order (earlier wins). Deterministic.
``strength``
    a weighted draw without replacement, chance proportional to strength (the
    largest strength among a message's producers), seeded.
``random``
    a uniform draw without replacement, seeded.
``bid``
    the highest effective bids (:mod:`mrcps.bidding`), carried in the candidates'
    ``strength`` field; ties by file order. Deterministic.

**Candidates** are built by :mod:`mrcps.candidates` (:func:`candidates`, one per distinct
action, carrying its best producer's rank); this module re-exports its names.

By default messages from the outside world are kept before internal ones; when
they alone exceed ``m``, the first ``m`` posted are kept under ``priority`` and ``bid``
and a uniform draw decides under ``strength`` and ``random``. With ``external_first=False``
external messages compete like a production of priority 0 and strength 1 that
comes before every production in file order. Dropped messages are returned,
never silently lost.
"""

from __future__ import annotations

import itertools
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mrcps.candidates import (
    Candidate,
    CandidateArrays,
    CandidateColumns,
    Producers,
    best_per_message,
    candidate_arrays,
    candidates,
)
from mrcps.policies import POLICIES, RankColumns, strategy

__all__ = [
    "POLICIES",
    "Candidate",
    "CandidateArrays",
    "CandidateColumns",
    "Producers",
    "Selection",
    "best_per_message",
    "candidate_arrays",
    "candidates",
    "check_policy",
    "deal_round_robin",
    "select",
    "select_fair",
]

#: the draws a policy that draws none is handed (never read)
_NO_DRAWS = np.zeros(0, dtype=np.float64)


@dataclass(frozen=True, slots=True)
class Selection:
    """The outcome: messages kept, messages dropped, and whether random numbers were drawn."""

    kept: list[int]
    dropped: list[int]
    drew_random: bool


def check_policy(policy: str) -> str:
    """Return ``policy`` if it is known.

    Raises:
        ConfigError: otherwise.
    """
    strategy(policy)
    return policy


def _ranking(cands: Sequence[Candidate], policy: str, rng: np.random.Generator) -> tuple[list[int], bool]:
    """All indices of ``cands``, best first by ``policy``, and whether randomness was used."""
    n = len(cands)
    if n <= 1:
        return list(range(n)), False
    rank = strategy(policy)
    _, pri, strength, order, _ = (np.array(col) for col in zip(*cands, strict=True))
    u = rng.random(n) if rank.draws else _NO_DRAWS
    return np.lexsort(rank.sort_keys(RankColumns(pri, strength.astype(np.float64), order), u)).tolist(), rank.draws


def _choose(cands: Sequence[Candidate], k: int, policy: str, rng: np.random.Generator) -> tuple[list[int], bool]:
    """Indices of ``k`` of ``cands`` by ``policy``, and whether randomness was used."""
    if k >= len(cands):
        return list(range(len(cands))), False
    if k <= 0:
        return [], False
    order, drew = _ranking(cands, policy, rng)
    return order[:k], drew


def select(
    external: Sequence[int],
    internal: Sequence[Candidate],
    capacity: int | None,
    policy: str,
    rng: np.random.Generator,
    *,
    external_first: bool = True,
) -> Selection:
    """Choose the messages of the new list.

    Args:
        external: distinct messages posted by the outside world, in posting order.
        internal: distinct production actions not among ``external``, one candidate each.
        capacity: the list capacity ``m``, or ``None`` for no limit.
        policy: ``priority``, ``strength``, ``random`` or ``bid``.
        rng: the seeded generator random policies draw from.
        external_first: keep external messages before internal ones.

    Returns:
        The selection; ``kept`` and ``dropped`` are in no particular order.
    """
    total = len(external) + len(internal)
    if capacity is None or total <= capacity:
        return Selection([*external, *(c.message for c in internal)], [], False)
    if external_first:
        ext_idx, drew_ext = _choose_external(external, capacity, policy, rng)
        int_idx, drew_int = _choose(internal, capacity - len(ext_idx), policy, rng)
        kept = [external[i] for i in ext_idx] + [internal[i].message for i in int_idx]
        drew = drew_ext or drew_int
    else:
        pool = [Candidate(m, 0, 1.0, -len(external) + i) for i, m in enumerate(external)] + list(internal)
        idx, drew = _choose(pool, capacity, policy, rng)
        kept = [pool[i].message for i in idx]
    kept_set = set(kept)
    dropped = [m for m in external if m not in kept_set]
    dropped += [m for m in (c.message for c in internal) if m not in kept_set]
    return Selection(kept, dropped, drew)


def _rank_groups(
    groups: Sequence[Sequence[Candidate]], policy: str, rng: np.random.Generator
) -> tuple[list[list[int]], bool]:
    """Each group's messages, best first by ``policy`` (as :func:`_ranking` ranks one group), for all
    groups at once: one sort, and for the random policies the draws of the groups of two or more
    candidates, in group order, exactly as ranking them one by one would draw."""
    flat = [c for g in groups for c in g]
    if not flat:
        return [[] for _ in groups], False
    sizes = np.array([len(g) for g in groups], dtype=np.int64)
    group = np.repeat(np.arange(len(groups), dtype=np.int64), sizes)
    msg, pri, strength, order, _ = (np.array(col) for col in zip(*flat, strict=True))
    rank = strategy(policy)
    drew = False
    u = _NO_DRAWS
    if rank.draws:
        drawn = sizes[group] > 1  # a group of one is not ranked, and draws nothing
        u = np.zeros(len(flat))
        u[drawn] = rng.random(int(drawn.sum()))
        drew = bool(drawn.any())
    idx = np.lexsort((*rank.sort_keys(RankColumns(pri, strength.astype(np.float64), order), u), group))
    ranked = msg[idx].tolist()
    bounds = np.concatenate([[0], np.cumsum(sizes)]).tolist()
    return [ranked[a:b] for a, b in itertools.pairwise(bounds)], drew


def deal_round_robin(
    queues: Sequence[Sequence[int]], capacity: int, start: int, kept: list[int], kept_set: set[int]
) -> None:
    """Deal places one at a time, round-robin from queue ``start % len(queues)``: each queue in its turn
    takes its next message not already kept; until ``kept`` holds ``capacity`` or the queues run dry.
    O(places + messages), whatever the number of queues."""
    n = len(queues)
    if not n:
        return
    first = start % n
    turns = deque(q for q in [*range(first, n), *range(first)] if queues[q])
    pos = [0] * n
    while len(kept) < capacity and turns:
        q = turns.popleft()
        queue = queues[q]
        i = pos[q]
        while i < len(queue) and queue[i] in kept_set:
            i += 1
        if i < len(queue):
            kept.append(queue[i])
            kept_set.add(queue[i])
            i += 1
            if i < len(queue):
                turns.append(q)
        pos[q] = i


def _choose_external(
    external: Sequence[int], capacity: int, policy: str, rng: np.random.Generator
) -> tuple[list[int], bool]:
    """Indices of the external messages kept first: all that fit; beyond, the first posted under a
    policy that draws no random numbers (``priority``, ``bid``), a uniform draw otherwise."""
    if len(external) <= capacity:
        return list(range(len(external))), False
    cands = [Candidate(m, 0, 1.0, i) for i, m in enumerate(external)]
    return _choose(cands, capacity, "random" if strategy(policy).draws else "priority", rng)


def select_fair(
    external: Sequence[int],
    groups: Sequence[Sequence[Candidate]],
    capacity: int | None,
    policy: str,
    rng: np.random.Generator,
    *,
    external_first: bool = True,
    start: int = 0,
) -> Selection:
    """Choose the new list so that no group (robot) can starve the others of list space.

    Each group's candidates are ranked by ``policy``; free places are then dealt out one
    at a time, round-robin over the groups that still have candidates, beginning with group
    ``start % len(groups)`` (pass the step number to rotate who gets the odd place). A message
    several groups post is kept once and takes only the first group's place. With
    ``external_first=False`` external messages take part as one more group, group 0, in
    posting order.

    Args:
        external: distinct external messages, in posting order.
        groups: per robot, distinct candidates (not among ``external``).
        capacity: the list capacity, or ``None``.
        policy: ``priority``, ``strength``, ``random`` or ``bid``.
        rng: the generator random policies draw from.
        external_first: keep external messages before all others.
        start: the group dealt first.
    """
    total = len(external) + len({c.message for g in groups for c in g})
    if capacity is None or total <= capacity:
        return Selection([*external, *dict.fromkeys(c.message for g in groups for c in g)], [], False)
    queues: list[list[int]] = []
    drew = False
    if external_first:
        ext_idx, drew = _choose_external(external, capacity, policy, rng)
        kept = [external[i] for i in ext_idx]
    else:
        kept = []
        queues.append(list(external))
    ranked, drew_g = _rank_groups(groups, policy, rng)
    drew = drew or drew_g
    queues += ranked
    kept_set = set(kept)
    deal_round_robin(queues, capacity, start, kept, kept_set)
    dropped = [m for m in external if m not in kept_set]
    dropped += [m for m in dict.fromkeys(c.message for g in groups for c in g) if m not in kept_set]
    return Selection(kept, dropped, drew)

"""Selection of the messages that fit the list's capacity (paper §II, step 4).

When more than ``m`` distinct messages compete for the new list, ``m`` are kept:

``priority``
    by the best producing production's priority, then its strength, then file
    order (earlier wins). Deterministic.
``strength``
    a weighted draw without replacement, chance proportional to strength (the
    largest strength among a message's producers), seeded.
``random``
    a uniform draw without replacement, seeded.
``bid``
    the highest effective bids (:mod:`mrcps.learning.bidding`), carried in the candidates'
    ``strength`` field; ties by file order. Deterministic.

By default messages from the outside world are kept before internal ones; when
they alone exceed ``m``, the first ``m`` posted are kept under ``priority`` and a
uniform draw decides under the other policies. With ``external_first=False``
external messages compete like a production of priority 0 and strength 1 that
comes before every production in file order. Dropped messages are returned,
never silently lost.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mrcps.errors import ConfigError

__all__ = ["POLICIES", "Candidate", "Selection", "select", "select_fair"]

POLICIES = ("priority", "strength", "random", "bid")


@dataclass(frozen=True, slots=True)
class Candidate:
    """A message competing for list space and the rank of its best producer."""

    message: int
    priority: int
    strength: float
    order: int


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
    if policy not in POLICIES:
        raise ConfigError(f"unknown selection policy {policy!r}: expected one of {', '.join(POLICIES)}")
    return policy


def _ranking(cands: Sequence[Candidate], policy: str, rng: np.random.Generator) -> tuple[list[int], bool]:
    """All indices of ``cands``, best first by ``policy``, and whether randomness was used."""
    if policy == "priority" or len(cands) <= 1:
        order = sorted(range(len(cands)), key=lambda i: (-cands[i].priority, -cands[i].strength, cands[i].order))
        return order, False
    if policy == "bid":
        return sorted(range(len(cands)), key=lambda i: (-cands[i].strength, cands[i].order)), False
    u = rng.random(len(cands))
    if policy == "random":
        keys = u
    else:  # Efraimidis-Spirakis: key = u ** (1 / w); zero strengths come last, in random order
        w = np.array([c.strength for c in cands], dtype=float)
        with np.errstate(divide="ignore"):
            keys = np.where(w > 0, np.log(u) / np.where(w > 0, w, 1.0), -np.inf)
    return [int(i) for i in np.lexsort((u, -keys))], True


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
        policy: ``priority``, ``strength`` or ``random``.
        rng: the seeded generator random policies draw from.
        external_first: keep external messages before internal ones.

    Returns:
        The selection; ``kept`` and ``dropped`` are in no particular order.
    """
    total = len(external) + len(internal)
    if capacity is None or total <= capacity:
        return Selection([*external, *(c.message for c in internal)], [], False)
    if external_first:
        ext_cands = [Candidate(m, 0, 1.0, i) for i, m in enumerate(external)]
        ext_policy = "priority" if policy in ("priority", "bid") else "random"
        ext_idx, drew_ext = _choose(ext_cands, capacity, ext_policy, rng)
        int_idx, drew_int = _choose(internal, capacity - len(ext_idx), policy, rng)
        kept = [external[i] for i in ext_idx] + [internal[i].message for i in int_idx]
        drew = drew_ext or drew_int
    else:
        pool = [Candidate(m, 0, 1.0, -len(external) + i) for i, m in enumerate(external)] + list(internal)
        idx, drew = _choose(pool, capacity, policy, rng)
        kept = [pool[i].message for i in idx]
    kept_set = set(kept)
    dropped = [m for m in external if m not in kept_set] + [c.message for c in internal if c.message not in kept_set]
    return Selection(kept, dropped, drew)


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
        policy: ``priority``, ``strength`` or ``random``.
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
        ext_idx, drew = _choose(
            [Candidate(m, 0, 1.0, i) for i, m in enumerate(external)],
            capacity,
            "priority" if policy in ("priority", "bid") else "random",
            rng,
        )
        kept = [external[i] for i in ext_idx]
    else:
        kept = []
        queues.append(list(external))
    for g in groups:
        order, drew_g = _ranking(g, policy, rng)
        drew = drew or drew_g
        queues.append([g[i].message for i in order])
    kept_set = set(kept)
    n = len(queues)
    pos = [0] * n
    turn = (start % n) if n else 0
    while len(kept) < capacity and any(pos[i] < len(queues[i]) for i in range(n)):
        q = turn % n
        while pos[q] < len(queues[q]) and queues[q][pos[q]] in kept_set:
            pos[q] += 1
        if pos[q] < len(queues[q]):
            m = queues[q][pos[q]]
            pos[q] += 1
            kept.append(m)
            kept_set.add(m)
        turn += 1
    dropped = [m for m in external if m not in kept_set]
    dropped += [m for m in dict.fromkeys(c.message for g in groups for c in g) if m not in kept_set]
    return Selection(kept, dropped, drew)

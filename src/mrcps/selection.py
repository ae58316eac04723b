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
    the highest effective bids (:mod:`mrcps.bidding`), carried in the candidates'
    ``strength`` field; ties by file order. Deterministic.

**Candidates.** :func:`candidates` is the one function that turns satisfied productions into
candidates, for every policy and every caller (the production system, the multi-robot system,
the robot processors, learning): one candidate per distinct action (per robot, when asked),
carrying its *best producer*'s rank — under ``bid`` the highest effective bid, otherwise the
highest priority, then strength — with ties broken by ``order`` (file order; in a multi-robot
system ``robot << 32 | index``, so it is the same wherever the matching ran). Candidates come
in ``order`` of their best producer. :func:`best_per_message` merges candidates computed
separately (robot by robot, on robot processors) into exactly what :func:`candidates` gives
for the whole set.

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
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from mrcps.bidding import BidParams, effective_bids, specificities
from mrcps.errors import ConfigError
from mrcps.production import ProductionSet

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
    "select",
    "select_fair",
]

POLICIES = ("priority", "strength", "random", "bid")


class Candidate(NamedTuple):
    """A message competing for list space and the rank of its best producer (and its group: the robot)."""

    message: int
    priority: int
    strength: float
    order: int
    group: int = 0


@dataclass(frozen=True, slots=True)
class Selection:
    """The outcome: messages kept, messages dropped, and whether random numbers were drawn."""

    kept: list[int]
    dropped: list[int]
    drew_random: bool


@dataclass(frozen=True)
class Producers:
    """What ranks each production of a set as the producer of its action (arrays in file order).

    Attributes:
        actions: the distinct action values; ``action[i]`` indexes them.
        action: per production, its action's index.
        priority: per production.
        strength: likewise.
        specificity: likewise.
        group: per production, its owner (the robot, 0-based; 0 in a plain set).
        order: per production, the tie-break rank (``group << 32 | index within the group``).
    """

    actions: tuple[int, ...]
    action: npt.NDArray[np.int64]
    priority: npt.NDArray[np.int64]
    strength: npt.NDArray[np.float64]
    specificity: npt.NDArray[np.float64]
    group: npt.NDArray[np.int64]
    order: npt.NDArray[np.int64]

    @classmethod
    def of(cls, ps: ProductionSet, group: int | Sequence[int] = 0, local: Sequence[int] | None = None) -> Producers:
        """The producers of ``ps``; ``group`` is one owner for all or one per production, ``local``
        each production's index within its owner's set (default: its index in ``ps``)."""
        n = len(ps)
        action_of: dict[int, int] = {}
        action = np.array([action_of.setdefault(p.action_value, len(action_of)) for p in ps], dtype=np.int64)
        groups = np.full(n, group, dtype=np.int64) if isinstance(group, int) else np.asarray(group, dtype=np.int64)
        idx = np.arange(n, dtype=np.int64) if local is None else np.asarray(local, dtype=np.int64)
        return cls(
            tuple(action_of),
            action,
            np.array([p.priority for p in ps], dtype=np.int64),
            np.array([p.strength for p in ps], dtype=np.float64),
            specificities(ps),
            groups,
            (groups << 32) | idx,
        )


class CandidateArrays(NamedTuple):
    """Candidates as arrays, one entry per candidate (what :func:`candidates` makes tuples of):
    ``action`` indexes :attr:`Producers.actions`; the rest as :class:`Candidate`'s fields."""

    action: npt.NDArray[np.int64]
    priority: npt.NDArray[np.int64]
    strength: npt.NDArray[np.float64]
    order: npt.NDArray[np.int64]
    group: npt.NDArray[np.int64]


class CandidateColumns(Sequence[Candidate]):
    """Candidates of at most 64-bit messages held as columns (what robot processors post, merged
    by the supervisor): the new list is made from :attr:`message` alone when it fits, and the
    :class:`Candidate` tuples are made only when something asks for them (selection over
    capacity, command priorities, a trace).

    Args:
        message: one entry per candidate.
        priority: likewise.
        strength: likewise.
        order: likewise.
        group: likewise.
        policy: when given, the tuples are :func:`best_per_message` of the candidates under it.
    """

    def __init__(
        self,
        message: npt.NDArray[np.uint64],
        priority: npt.NDArray[np.int64],
        strength: npt.NDArray[np.float64],
        order: npt.NDArray[np.uint64] | npt.NDArray[np.int64],
        group: npt.NDArray[np.int64],
        *,
        policy: str | None = None,
    ) -> None:
        self.message, self.priority, self.strength, self.order, self.group = message, priority, strength, order, group
        self._policy = policy
        self._tuples: list[Candidate] | None = None

    def tuples(self) -> list[Candidate]:
        """The candidates as tuples (made once)."""
        if self._tuples is None:
            made = _tuples(self.message.tolist(), self.priority, self.strength, self.order, self.group)
            self._tuples = best_per_message(made, self._policy) if self._policy is not None else made
        return self._tuples

    def __len__(self) -> int:
        return len(self.tuples())

    def __getitem__(self, i):  # type: ignore[no-untyped-def]
        return self.tuples()[i]

    def __iter__(self) -> Iterator[Candidate]:
        return iter(self.tuples())


def candidate_arrays(
    producers: Producers,
    satisfied: Sequence[int] | npt.NDArray[np.int64],
    policy: str,
    *,
    strengths: npt.NDArray[np.float64] | None = None,
    bid_params: BidParams | None = None,
    noise: np.random.Generator | None = None,
    by_group: bool = False,
) -> CandidateArrays:
    """:func:`candidates` as arrays (the same candidates in the same order, no tuples made): what
    a robot processor hosting many robots puts on the wire in one piece."""
    sat = np.asarray(satisfied, dtype=np.int64)
    if not len(sat):
        empty = np.zeros(0, dtype=np.int64)
        return CandidateArrays(empty, empty, np.zeros(0, dtype=np.float64), empty, empty)
    act = producers.action[sat]
    pri = producers.priority[sat]
    s = (producers.strength if strengths is None else strengths)[sat]
    if policy == "bid":
        s = effective_bids(s, producers.specificity[sat], bid_params or BidParams(), noise)
        first_key = np.zeros(len(sat), dtype=np.int64)
    else:
        first_key = pri
    grp = producers.group[sat] if by_group else np.zeros(len(sat), dtype=np.int64)
    order = producers.order[sat]
    idx = np.lexsort((order, -s, -first_key, act, grp))
    head = np.ones(len(idx), dtype=np.bool_)
    head[1:] = (act[idx[1:]] != act[idx[:-1]]) | (grp[idx[1:]] != grp[idx[:-1]])
    best = idx[head]
    best = best[np.argsort(order[best], kind="stable")]
    return CandidateArrays(act[best], pri[best], s[best], order[best], producers.group[sat][best])


def candidates(
    producers: Producers,
    satisfied: Sequence[int] | npt.NDArray[np.int64],
    policy: str,
    *,
    strengths: npt.NDArray[np.float64] | None = None,
    bid_params: BidParams | None = None,
    noise: np.random.Generator | None = None,
    by_group: bool = False,
) -> list[Candidate]:
    """The candidates the ``satisfied`` productions post: one per distinct action (per group and
    action with ``by_group``), carrying its best producer's rank, in ``order`` of that producer.

    Args:
        producers: the set's producer table.
        satisfied: indices of the satisfied productions.
        policy: the selection policy (``bid`` ranks by effective bid; the others by priority, then strength).
        strengths: current strengths (default: the productions' own).
        bid_params: bidding parameters for ``bid`` (default: SCS's).
        noise: draws the bid noise, one draw per satisfied production in index order, when given.
        by_group: one candidate per group and action instead of per action.

    Examples:
        >>> from mrcps.rulefile import parse_rules
        >>> ps = parse_rules("a: 0* / 11 priority=1\\nb: *0 / 11 priority=2\\nc: ** / 01\\n")
        >>> [(c.message, c.priority, c.order) for c in candidates(Producers.of(ps), [0, 1, 2], "priority")]
        [(3, 2, 1), (1, 0, 2)]
    """
    arrays = candidate_arrays(
        producers, satisfied, policy, strengths=strengths, bid_params=bid_params, noise=noise, by_group=by_group
    )
    actions = producers.actions
    messages = [actions[a] for a in arrays.action.tolist()]
    return _tuples(messages, arrays.priority, arrays.strength, arrays.order, arrays.group)


def _tuples(
    messages: list[int], priority: np.ndarray, strength: np.ndarray, order: np.ndarray, group: np.ndarray
) -> list[Candidate]:
    """Candidate tuples from columns (the messages already as ints)."""
    return [
        Candidate(*c)
        for c in zip(messages, priority.tolist(), strength.tolist(), order.tolist(), group.tolist(), strict=True)
    ]


def _rank_key(c: Candidate, policy: str) -> tuple[float, ...]:
    if policy == "bid":
        return (-c.strength, c.order)
    return (-c.priority, -c.strength, c.order)


def best_per_message(cands: Sequence[Candidate], policy: str) -> list[Candidate]:
    """One candidate per message, its best by ``policy`` (as :func:`candidates` ranks), in ``order``.

    Merging candidates computed group by group gives what :func:`candidates` computes for
    the whole set at once.
    """
    best: dict[int, Candidate] = {}
    for c in cands:
        cur = best.get(c.message)
        if cur is None or _rank_key(c, policy) < _rank_key(cur, policy):
            best[c.message] = c
    return sorted(best.values(), key=lambda c: c.order)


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
    n = len(cands)
    if n <= 1:
        return list(range(n)), False
    _, pri, strength, order, _ = (np.array(col) for col in zip(*cands, strict=True))
    if policy == "priority":
        return np.lexsort((order, -strength.astype(np.float64), -pri)).tolist(), False
    if policy == "bid":
        return np.lexsort((order, -strength.astype(np.float64))).tolist(), False
    u = rng.random(n)
    if policy == "random":
        keys = u
    else:  # Efraimidis-Spirakis: key = u ** (1 / w); zero strengths come last, in random order
        w = strength.astype(np.float64)
        with np.errstate(divide="ignore"):
            keys = np.where(w > 0, np.log(u) / np.where(w > 0, w, 1.0), -np.inf)
    return np.lexsort((u, -keys)).tolist(), True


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
    strength = strength.astype(np.float64)
    drew = False
    if policy == "priority":
        idx = np.lexsort((order, -strength, -pri, group))
    elif policy == "bid":
        idx = np.lexsort((order, -strength, group))
    else:
        drawn = sizes[group] > 1  # a group of one is not ranked, and draws nothing
        u = np.zeros(len(flat))
        u[drawn] = rng.random(int(drawn.sum()))
        drew = bool(drawn.any())
        if policy == "random":
            keys = u
        else:
            with np.errstate(divide="ignore"):
                keys = np.where(strength > 0, np.log(u) / np.where(strength > 0, strength, 1.0), -np.inf)
        idx = np.lexsort((u, -keys, group))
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
    """Indices of the external messages kept first: all that fit; beyond, the first posted under
    ``priority`` and ``bid``, a uniform draw otherwise."""
    if len(external) <= capacity:
        return list(range(len(external))), False
    cands = [Candidate(m, 0, 1.0, i) for i, m in enumerate(external)]
    return _choose(cands, capacity, "priority" if policy in ("priority", "bid") else "random", rng)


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

"""The candidates of a step: satisfied productions turned into messages competing for list space
(paper §II, step 4).

:func:`candidates` is the one function that turns satisfied productions into candidates, for
every policy and every caller (the production system, the multi-robot system, the robot
processors, learning): one candidate per distinct action (per robot, when asked), carrying its
*best producer*'s rank — under ``bid`` the highest effective bid, otherwise the highest
priority, then strength (what ranks the producers is the policy's strategy,
:mod:`mrcps.policies`) — with ties broken by ``order`` (file order; in a multi-robot system
``robot << 32 | index``, so it is the same wherever the matching ran). Candidates come in
``order`` of their best producer. :func:`best_per_message` merges candidates computed
separately (robot by robot, on robot processors) into exactly what :func:`candidates` gives for
the whole set. :mod:`mrcps.selection` re-exports every name.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple, overload

import numpy as np
import numpy.typing as npt

from mrcps.bidding import BidParams, specificities
from mrcps.policies import strategy
from mrcps.production import ProductionSet

__all__ = [
    "Candidate",
    "CandidateArrays",
    "CandidateColumns",
    "Producers",
    "best_per_message",
    "candidate_arrays",
    "candidates",
    "group_of",
    "index_of",
    "order_of",
]

#: the bits of an ``order`` that hold the index within the group (the group is above them)
ORDER_INDEX_BITS = 32
_LOW = (1 << ORDER_INDEX_BITS) - 1


def _n(x: Any, n: int) -> Any:
    """``n`` in the type that shifts or masks ``x``: ``np.uint64`` for a ``uint64`` array."""
    return np.uint64(n) if getattr(x, "dtype", None) == np.uint64 else n


@overload
def order_of(group: int, index: int) -> int: ...
@overload
def order_of(group: np.ndarray, index: np.ndarray | int) -> np.ndarray: ...
@overload
def order_of(group: int, index: np.ndarray) -> np.ndarray: ...
def order_of(group: Any, index: Any) -> Any:
    """The tie-break rank of production ``index`` of group (robot, 0-based) ``group``:
    ``group << 32 | index`` (ints or arrays; a ``uint64`` array stays one).

    Examples:
        >>> order_of(2, 5), group_of(order_of(2, 5)), index_of(order_of(2, 5))
        (8589934597, 2, 5)
    """
    return (group << _n(group, ORDER_INDEX_BITS)) | (index & _n(index, _LOW))


@overload
def group_of(order: int) -> int: ...
@overload
def group_of(order: np.ndarray) -> np.ndarray: ...
def group_of(order: Any) -> Any:
    """The group (robot, 0-based) an ``order`` names (ints or arrays)."""
    return order >> _n(order, ORDER_INDEX_BITS)


@overload
def index_of(order: int) -> int: ...
@overload
def index_of(order: np.ndarray) -> np.ndarray: ...
def index_of(order: Any) -> Any:
    """The index within its group that an ``order`` names (ints or arrays)."""
    return order & _n(order, _LOW)


class Candidate(NamedTuple):
    """A message competing for list space and the rank of its best producer (and its group: the robot)."""

    message: int
    priority: int
    strength: float
    order: int
    group: int = 0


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
            order_of(groups, idx),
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
    first_key, s = strategy(policy).producer_keys(pri, s, producers.specificity[sat], bid_params, noise)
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


def best_per_message(cands: Sequence[Candidate], policy: str) -> list[Candidate]:
    """One candidate per message, its best by ``policy`` (as :func:`candidates` ranks), in ``order``.

    Merging candidates computed group by group gives what :func:`candidates` computes for
    the whole set at once.
    """
    rank_key = strategy(policy).rank_key
    best: dict[int, Candidate] = {}
    for c in cands:
        cur = best.get(c.message)
        if cur is None or rank_key(c) < rank_key(cur):
            best[c.message] = c
    return sorted(best.values(), key=lambda c: c.order)

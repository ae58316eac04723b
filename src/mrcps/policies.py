"""The selection policies as strategies (paper §II, step 4), one class each, in one table.

A policy says how the candidates competing for list space are ranked (as CLIPS keeps its
conflict-resolution strategies apart, each its own object): what ranks a message's producers,
which of two candidates for one message is the better, the sort keys that rank many
candidates, and whether ranking draws random numbers. :mod:`mrcps.selection` runs the
selection with them; :data:`STRATEGIES` is the one table, :data:`POLICIES` its names.

Examples:
    >>> POLICIES
    ('priority', 'strength', 'random', 'bid')
    >>> [STRATEGIES[name].draws for name in POLICIES]
    [False, True, True, False]
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar, NamedTuple, Protocol

import numpy as np
import numpy.typing as npt

from mrcps.bidding import BidParams, effective_bids
from mrcps.errors import ConfigError

if TYPE_CHECKING:
    from collections.abc import Mapping

__all__ = [
    "POLICIES",
    "STRATEGIES",
    "BidPolicy",
    "PriorityPolicy",
    "RandomPolicy",
    "RankColumns",
    "Ranked",
    "SelectionPolicy",
    "StrengthPolicy",
    "strategy",
]


class Ranked(Protocol):
    """What a policy ranks: a candidate's priority, strength and file order."""

    @property
    def priority(self) -> int: ...

    @property
    def strength(self) -> float: ...

    @property
    def order(self) -> int: ...


Arrays = tuple[npt.NDArray[np.generic], ...]


class RankColumns(NamedTuple):
    """The ranks of many candidates, one entry each (what :meth:`SelectionPolicy.sort_keys` sorts)."""

    priority: npt.NDArray[np.int64]
    strength: npt.NDArray[np.float64]
    order: npt.NDArray[np.int64]


class SelectionPolicy:
    """A selection policy: how candidates are ranked when the list overflows.

    Attributes:
        name: the policy's name in rule files, system files and ``--policy``.
        draws: whether ranking draws random numbers (one per ranked candidate).
    """

    name: ClassVar[str]
    draws: ClassVar[bool] = False

    def producer_keys(
        self,
        priority: npt.NDArray[np.int64],
        strength: npt.NDArray[np.float64],
        specificity: npt.NDArray[np.float64],
        bid_params: BidParams | None,
        noise: np.random.Generator | None,
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        """(first key, strength) that rank the producers of one message, best first by the first key
        descending, then the strength descending; the strength is what the candidate carries."""
        return priority, strength

    def rank_key(self, c: Ranked) -> tuple[float, ...]:
        """The key of a candidate among those of one message: the smallest is the best."""
        return (-c.priority, -c.strength, c.order)

    def sort_keys(self, c: RankColumns, u: npt.NDArray[np.float64]) -> Arrays:
        """The :func:`numpy.lexsort` keys (least significant first) that rank the candidates ``c``
        best first; ``u`` holds one uniform draw per candidate when :attr:`draws` (else it is not read)."""
        return (c.order, -c.strength, -c.priority)


class PriorityPolicy(SelectionPolicy):
    """``priority``: the best producer's priority, then its strength, then file order. Deterministic."""

    name = "priority"


class StrengthPolicy(SelectionPolicy):
    """``strength``: a weighted draw without replacement, chance proportional to strength, seeded
    (Efraimidis–Spirakis: key ``u ** (1 / w)``; zero strengths come last, in random order)."""

    name = "strength"
    draws = True

    def sort_keys(self, c: RankColumns, u: npt.NDArray[np.float64]) -> Arrays:
        with np.errstate(divide="ignore"):
            keys = np.where(c.strength > 0, np.log(u) / np.where(c.strength > 0, c.strength, 1.0), -np.inf)
        return (u, -keys)


class RandomPolicy(SelectionPolicy):
    """``random``: a uniform draw without replacement, seeded."""

    name = "random"
    draws = True

    def sort_keys(self, c: RankColumns, u: npt.NDArray[np.float64]) -> Arrays:
        return (u, -u)


class BidPolicy(SelectionPolicy):
    """``bid``: the highest effective bids (:mod:`mrcps.bidding`), carried in the candidates'
    ``strength`` field; ties by file order. Deterministic."""

    name = "bid"

    def producer_keys(
        self,
        priority: npt.NDArray[np.int64],
        strength: npt.NDArray[np.float64],
        specificity: npt.NDArray[np.float64],
        bid_params: BidParams | None,
        noise: np.random.Generator | None,
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        bids = effective_bids(strength, specificity, bid_params or BidParams(), noise)
        return np.zeros(len(strength), dtype=np.int64), bids

    def rank_key(self, c: Ranked) -> tuple[float, ...]:
        return (-c.strength, c.order)

    def sort_keys(self, c: RankColumns, u: npt.NDArray[np.float64]) -> Arrays:
        return (c.order, -c.strength)


#: the one table of selection policies: name -> strategy, in the order they are listed
STRATEGIES: Mapping[str, SelectionPolicy] = {
    p.name: p for p in (PriorityPolicy(), StrengthPolicy(), RandomPolicy(), BidPolicy())
}

#: the selection policies' names
POLICIES: tuple[str, ...] = tuple(STRATEGIES)


def strategy(policy: str) -> SelectionPolicy:
    """The strategy of the policy named ``policy``.

    Raises:
        ConfigError: no policy has that name.

    Examples:
        >>> strategy("bid").rank_key.__qualname__
        'BidPolicy.rank_key'
    """
    try:
        return STRATEGIES[policy]
    except KeyError:
        raise ConfigError(f"unknown selection policy {policy!r}: expected one of {', '.join(POLICIES)}") from None

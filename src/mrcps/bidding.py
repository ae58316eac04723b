"""Strength and bidding, in the form of Goldberg's Simple Classifier System (SCS).

A satisfied production bids for list space::

    bid           = c_bid · (b1 + b2 · specificity) · strength
    effective bid = c_bid · (e1 + e2 · specificity) · strength + N(0, σ)

``specificity`` is the fraction of non-``*`` positions over the production's conditions, so a
bid stays below the strength at any width. The ``bid`` selection policy keeps the ``m``
highest effective bids; the winners pay their (non-noisy) bid to their suppliers (the bucket
brigade, :mod:`mrcps.learning.adaptive`). Every bidder pays a bid tax, every production a life
tax.

This arithmetic is part of the core's selection (:func:`mrcps.selection.candidates` ranks
producers by effective bid under the ``bid`` policy), so every caller — the single production
system, the multi-robot system, the robot processors and learning — bids the same way.

Defaults are SCS's published ones (Goldberg 1989): c_bid 0.1, b1 0.25, b2 0.125, e1 0.25,
e2 0.125, σ 0.075, bid tax 0.01, life tax 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from mrcps.production import Production, ProductionSet

__all__ = ["BidParams", "bid", "effective_bid", "effective_bids", "specificities", "specificity"]


@dataclass(frozen=True)
class BidParams:
    """SCS bidding and tax parameters (names as in Goldberg's SCS)."""

    c_bid: float = 0.1
    b1: float = 0.25
    b2: float = 0.125
    e1: float = 0.25
    e2: float = 0.125
    bid_sigma: float = 0.075
    bid_tax: float = 0.01
    life_tax: float = 0.0


def specificity(p: Production) -> float:
    """The fraction of non-``*`` positions over all of ``p``'s conditions, in [0, 1]."""
    total = sum(c.width for c in p.conditions)
    return sum(c.width - c.pattern.count("*") for c in p.conditions) / total


def bid(strength: float, spec: float, params: BidParams) -> float:
    """What a winner pays: ``c_bid · (b1 + b2 · spec) · strength``."""
    return params.c_bid * (params.b1 + params.b2 * spec) * strength


def effective_bid(strength: float, spec: float, params: BidParams, rng: np.random.Generator | None = None) -> float:
    """What it competes with: ``c_bid · (e1 + e2 · spec) · strength``, plus N(0, σ) when ``rng`` is given."""
    value = params.c_bid * (params.e1 + params.e2 * spec) * strength
    if rng is not None and params.bid_sigma > 0:
        value += float(rng.normal(0.0, params.bid_sigma))
    return value


def specificities(ps: ProductionSet) -> npt.NDArray[np.float64]:
    """:func:`specificity` of every production of ``ps``, in file order."""
    return np.array([specificity(p) for p in ps], dtype=np.float64)


def effective_bids(
    strengths: npt.NDArray[np.float64],
    specs: npt.NDArray[np.float64],
    params: BidParams,
    rng: np.random.Generator | None = None,
) -> npt.NDArray[np.float64]:
    """:func:`effective_bid` for many producers at once (noise drawn in their order when ``rng`` is given)."""
    value = params.c_bid * (params.e1 + params.e2 * specs) * strengths
    if rng is not None and params.bid_sigma > 0:
        value = value + rng.normal(0.0, params.bid_sigma, size=len(value))
    return value

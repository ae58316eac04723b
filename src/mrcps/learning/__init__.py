"""Adaptive productions (paper §V, items 2–4): strengths, bidding, bucket brigade, GA, expert advice.

The public names are exported here (``from mrcps.learning import AdaptiveSimulation, train_once``),
each imported from its module the first time it is used, so importing the package imports none of
its modules.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from mrcps._exports import lazy_exports

if TYPE_CHECKING:
    from mrcps.learning.adaptive import AdaptiveSimulation, program_of, random_rules, rules_of
    from mrcps.learning.bidding import BidParams, bid, effective_bid, effective_bids, specificities, specificity
    from mrcps.learning.ga import GAParams, Rule, breed, cover, crowding_victim
    from mrcps.learning.train import (
        LearnedProgram,
        TrainResult,
        distinct_rules,
        evaluate,
        format_program,
        learned_program,
        train_once,
    )

#: per module, the public names it defines
_EXPORTS: dict[str, tuple[str, ...]] = {
    "adaptive": ("AdaptiveSimulation", "program_of", "random_rules", "rules_of"),
    "bidding": ("BidParams", "bid", "effective_bid", "effective_bids", "specificities", "specificity"),
    "ga": ("GAParams", "Rule", "breed", "cover", "crowding_victim"),
    "train": (
        "LearnedProgram",
        "TrainResult",
        "distinct_rules",
        "evaluate",
        "format_program",
        "learned_program",
        "train_once",
    ),
}

__all__ = [
    "AdaptiveSimulation",
    "BidParams",
    "GAParams",
    "LearnedProgram",
    "Rule",
    "TrainResult",
    "bid",
    "breed",
    "cover",
    "crowding_victim",
    "distinct_rules",
    "effective_bid",
    "effective_bids",
    "evaluate",
    "format_program",
    "learned_program",
    "program_of",
    "random_rules",
    "rules_of",
    "specificities",
    "specificity",
    "train_once",
]

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

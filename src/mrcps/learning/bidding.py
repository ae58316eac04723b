"""SCS bidding for learning: the arithmetic lives in the core (:mod:`mrcps.bidding`)."""

from mrcps.bidding import BidParams, bid, effective_bid, effective_bids, specificities, specificity

__all__ = ["BidParams", "bid", "effective_bid", "effective_bids", "specificities", "specificity"]

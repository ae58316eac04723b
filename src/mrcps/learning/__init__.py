"""Adaptive productions (paper §V, items 2–4): strengths, bidding, bucket brigade, GA, expert advice."""

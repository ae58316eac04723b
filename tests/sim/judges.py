"""Judges for the tests (``--judge sim.judges:NAME``): callbacks that see every step."""

from __future__ import annotations

from typing import Any

#: ``len(sim.bodies.snapshots)`` at every step :func:`count_trails` saw
TRAILS_KEPT: list[int] = []


def too_large(sim: Any, record: Any) -> dict[int, float]:
    """A judge gone wrong at step 5: a payoff that would overflow a run's sum."""
    return {1: 1e300} if record.step >= 5 else {1: 1.0}


def count_trails(sim: Any, record: Any) -> dict[int, float]:
    """Nothing to robot 1; note how many position snapshots the run keeps."""
    TRAILS_KEPT.append(len(sim.bodies.snapshots))
    return {}

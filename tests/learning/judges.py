"""A judge for the tests: it likes every step of robot 1."""

from __future__ import annotations

from typing import Any


def every_step(sim: Any, record: Any) -> dict[int, float]:
    """One point to robot 1, every step."""
    return {1: 1.0}


def not_a_number(sim: Any, record: Any) -> dict[int, float]:
    """A judge gone wrong: NaN for robot 1."""
    return {1: float("nan")}

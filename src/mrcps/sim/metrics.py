"""Metrics and payoff: what the robots did and how well they did it (paper §V item 4).

:class:`Metrics` counts, per robot, the events of a run (:data:`METRICS`) in one integer
array, robot ``j`` in row ``j - 1``.

A :class:`PayoffFunction` is the one reward definition of the package: a weighted sum of the
per-step changes of a robot's metrics. The simulation scores every step with its scenario's
payoff function (plus any judges), and the PettingZoo adapter's rewards are the same numbers.
``lock_waits`` counts the steps a robot waited with a pending lock request;
``interlock_refusals`` every time the world's safety interlock, not the lock productions,
stopped a robot at a quadrant it did not hold or refused its MOVE or FAST into one.

A scenario names its weights in a ``[payoff]`` table; the defaults reward rats and punish
Clyde, collisions and refused commands:

==========================  =======
metric                      weight
==========================  =======
``rats_caught``             +10
``rats_grasped``            +10
``steps_near_elephant``     -0.1
``elephant_contacts``       -5
``robot_collisions``        -5
``commands_refused``        -0.01
==========================  =======

Under these weights the paper's program out-scores ``clyde-random`` (README). A person or a
script can add judgements with a callback (:attr:`mrcps.sim.simulation.Simulation.judges`).

Examples:
    >>> m = Metrics(2)
    >>> m.add("rats_caught", [2])
    >>> before = m.snapshot(); m.add("robot_collisions", [1, 2])
    >>> PayoffFunction().step(before, m.counts).tolist()
    [-5.0, -5.0]
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from mrcps.errors import ConfigError
from mrcps.limits import MAX_PAYOFF_WEIGHT

__all__ = ["DEFAULT_WEIGHTS", "METRICS", "Metrics", "PayoffFunction"]

METRICS = (
    "rats_caught",
    "rats_grasped",
    "steps_near_elephant",
    "elephant_contacts",
    "robot_collisions",
    "commands_refused",
    "conflicts",
    "lock_waits",
    "wall_stops",
    "interlock_refusals",
)
_COLUMN = {name: i for i, name in enumerate(METRICS)}

DEFAULT_WEIGHTS = {
    "rats_caught": 10.0,
    "rats_grasped": 10.0,
    "steps_near_elephant": -0.1,
    "elephant_contacts": -5.0,
    "robot_collisions": -5.0,
    "commands_refused": -0.01,
}


def _weight(where: str, value: float) -> float:
    """``value`` as a weight, if its magnitude is at most :data:`~mrcps.limits.MAX_PAYOFF_WEIGHT` (the one check)."""
    if not abs(value) <= MAX_PAYOFF_WEIGHT:  # NaN too
        raise ConfigError(
            f"{where}: a weight of magnitude at most {MAX_PAYOFF_WEIGHT:g} (MAX_PAYOFF_WEIGHT: "
            f"the payoff stays finite over any run), got {value!r}"
        )
    return float(value)


class Metrics:
    """Per-robot event counts: ``counts[j - 1, k]`` is robot ``j``'s count of ``METRICS[k]``.

    ``metrics[i]`` (robot ``i + 1``) is a dict snapshot of one row.
    """

    def __init__(self, robots: int) -> None:
        self.counts = np.zeros((robots, len(METRICS)), dtype=np.int64)

    def __len__(self) -> int:
        return len(self.counts)

    def __getitem__(self, i: int) -> dict[str, int]:
        return dict(zip(METRICS, self.counts[i].tolist(), strict=True))

    def column(self, name: str) -> np.ndarray:
        """The (writable) column of one metric."""
        return self.counts[:, _COLUMN[name]]

    def add(self, name: str, robots: Sequence[int] | np.ndarray, amount: int | np.ndarray = 1) -> None:
        """Count ``amount`` events of ``name`` for each of ``robots`` (indices from 1; repeats add up)."""
        if len(robots):
            np.add.at(self.counts[:, _COLUMN[name]], np.asarray(robots, dtype=np.int64) - 1, amount)

    def snapshot(self) -> np.ndarray:
        """A copy of the counts."""
        return self.counts.copy()

    def totals(self) -> dict[str, int]:
        """Each metric summed over the robots."""
        return dict(zip(METRICS, self.counts.sum(axis=0).tolist(), strict=True))


@dataclass(frozen=True)
class PayoffFunction:
    """Weights on metric changes."""

    weights: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_WEIGHTS))

    @classmethod
    def from_table(cls, table: Any, where: str, metrics: tuple[str, ...] = METRICS) -> PayoffFunction:
        """From a scenario's ``[payoff]`` table (missing metrics keep their default weight).

        Raises:
            ConfigError: an unknown metric or a weight that is not a finite number.
        """
        if not isinstance(table, dict):
            raise ConfigError(f"{where}: expected a table of metric = weight")
        weights = dict(DEFAULT_WEIGHTS)
        for key, value in table.items():
            if key not in metrics:
                raise ConfigError(f"{where}.{key}: unknown metric (expected one of {', '.join(metrics)})")
            if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
                raise ConfigError(f"{where}.{key}: expected a finite number, got {value!r}")
            weights[key] = _weight(f"{where}.{key}", value)
        return cls(weights)

    def __post_init__(self) -> None:
        for key, value in self.weights.items():
            _weight(f"payoff.{key}", value)

    @cached_property
    def vector(self) -> np.ndarray:
        """The weights as a vector over :data:`METRICS` (0 for unweighted metrics)."""
        return np.array([float(self.weights.get(k, 0.0)) for k in METRICS])

    def step(self, before: np.ndarray, after: np.ndarray) -> np.ndarray:
        """Every robot's payoff of going from counts ``before`` to ``after`` (rows of :class:`Metrics`)."""
        pay: np.ndarray = (after - before).astype(np.float64) @ self.vector
        return pay

    def __call__(self, before: Mapping[str, int], after: Mapping[str, int]) -> float:
        """The payoff of going from metrics ``before`` to ``after`` (one robot, as dicts)."""
        return sum(w * (after[k] - before[k]) for k, w in self.weights.items() if k in after)

"""Payoff: how well robots do their task, step by step (the expert's judgement, paper §V item 4).

A payoff function is a weighted sum of the per-step changes of a robot's metrics. A scenario
names its weights in a ``[payoff]`` table; the defaults reward rats and punish Clyde,
collisions and refused commands:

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
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from mrcps.errors import ConfigError

__all__ = ["DEFAULT_WEIGHTS", "PayoffFunction"]

DEFAULT_WEIGHTS = {
    "rats_caught": 10.0,
    "rats_grasped": 10.0,
    "steps_near_elephant": -0.1,
    "elephant_contacts": -5.0,
    "robot_collisions": -5.0,
    "commands_refused": -0.01,
}


@dataclass(frozen=True)
class PayoffFunction:
    """Weights on metric changes."""

    weights: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_WEIGHTS))

    @classmethod
    def from_table(cls, table: Any, where: str, metrics: tuple[str, ...]) -> PayoffFunction:
        """From a scenario's ``[payoff]`` table (missing metrics keep their default weight).

        Raises:
            ConfigError: an unknown metric or a weight that is not a number.
        """
        if not isinstance(table, dict):
            raise ConfigError(f"{where}: expected a table of metric = weight")
        weights = dict(DEFAULT_WEIGHTS)
        for key, value in table.items():
            if key not in metrics:
                raise ConfigError(f"{where}.{key}: unknown metric (expected one of {', '.join(metrics)})")
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"{where}.{key}: expected a number, got {value!r}")
            weights[key] = float(value)
        return cls(weights)

    def __call__(self, before: Mapping[str, int], after: Mapping[str, int]) -> float:
        """The payoff of going from metrics ``before`` to ``after``."""
        return sum(w * (after[k] - before[k]) for k, w in self.weights.items() if k in after)

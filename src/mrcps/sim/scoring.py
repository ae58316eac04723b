"""Scoring: the run's metrics and payoff, counted as the world moves (paper §V item 4).

:class:`Scoring` owns what the simulation counts: the per-robot :class:`~mrcps.sim.metrics.Metrics`,
the robot collisions (each pair once, when it starts touching), the elephant contacts (each
robot once per contact), and every robot's payoff: each step's from the scenario's
:class:`~mrcps.sim.metrics.PayoffFunction` over the change of the metrics, plus any judges'
(a person or a script, :attr:`mrcps.sim.simulation.Simulation.judges`), summed into the run's.

Examples:
    >>> from mrcps.sim.metrics import PayoffFunction
    >>> s = Scoring(2, PayoffFunction())
    >>> before = s.metrics.snapshot(); s.metrics.add("rats_caught", [2])
    >>> s.score(before, (), 1); s.payoff, s.last_payoff
    ([0.0, 10.0], [0.0, 10.0])
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from mrcps.errors import CheckpointError, ConfigError
from mrcps.limits import MAX_PAYOFF
from mrcps.sim._state_checks import LOOSE, Bounds, array_data, check_int, check_num, field, from_array
from mrcps.sim.metrics import Metrics, PayoffFunction

if TYPE_CHECKING:
    from mrcps.sim.motion import Physics

__all__ = ["Scoring"]


class Scoring:
    """The metrics, collisions, contacts and payoffs of a run of ``robots`` robots.

    Args:
        robots: how many robots.
        payoff: the scenario's payoff function.
    """

    #: the snapshot's keys (:meth:`snapshot`)
    KEYS: ClassVar[tuple[str, ...]] = (
        "collisions_total", "payoff", "last_payoff", "total", "contact", "colliding", "metrics",
    )  # fmt: skip
    _CONFIG: ClassVar[tuple[str, ...]] = ("n", "payoff_function")
    #: the counts before the last step (the trace's per-step events): set again by the next :meth:`score`
    _CACHES: ClassVar[tuple[str, ...]] = ("counts_before",)

    def __init__(self, robots: int, payoff: PayoffFunction) -> None:
        self.n = robots
        self.payoff_function = payoff
        self.metrics = Metrics(robots)
        #: the metric counts before the last step (the trace's per-step events are the difference)
        self.counts_before = self.metrics.snapshot()
        #: robot collisions so far (each pair once per contact)
        self.collisions_total = 0
        self._colliding = np.zeros(0, dtype=np.int64)
        self._contact = np.zeros(robots, dtype=bool)
        self._total = np.zeros(robots)
        #: each robot's payoff so far and in the last step (plain floats, robot ``j`` at ``j - 1``)
        self.payoff: list[float] = [0.0] * robots
        self.last_payoff: list[float] = [0.0] * robots

    def count_world(self, physics: Physics) -> None:
        """Count the steps near an elephant, the new elephant contacts and the new robot collisions."""
        near, touching = physics.near_elephants()
        self.metrics.column("steps_near_elephant")[near] += 1
        self.metrics.column("elephant_contacts")[touching & ~self._contact] += 1
        self._contact = touching
        pairs = physics.colliding_pairs()
        if len(pairs):
            new = np.setdiff1d(pairs, self._colliding, assume_unique=True)
            self.collisions_total += len(new)
            self.metrics.add("robot_collisions", np.concatenate([new // self.n, new % self.n]) + 1)
        self._colliding = pairs

    def score(self, before: np.ndarray, judged: Iterable[tuple[object, dict[int, float]]], step: int) -> None:
        """This step's payoff per robot: the payoff function over the change from ``before``, plus
        each judge's ``(judge, {robot index: payoff})`` of ``judged`` (taken in turn, after the
        payoff function's).

        Raises:
            ConfigError: a judge's payoff that is not finite or past :data:`~mrcps.limits.MAX_PAYOFF`.
        """
        self.counts_before = before
        pay = self.payoff_function.step(before, self.metrics.counts)
        for judge, payoffs in judged:
            for j, extra in payoffs.items():
                value = float(extra)
                if not abs(value) <= MAX_PAYOFF:  # NaN too: the payoff stays finite (limits.MAX_PAYOFF)
                    what = "not finite" if not math.isfinite(value) else f"past {MAX_PAYOFF:g} (MAX_PAYOFF)"
                    raise ConfigError(
                        f"judge {getattr(judge, '__qualname__', judge)}: step {step}, robot {j}: "
                        f"a payoff of {value!r} is {what}"
                    )
                pay[j - 1] += value
        self._total = self._total + pay
        self.last_payoff, self.payoff = pay.tolist(), self._total.tolist()

    def totals(self, grants: int, names: Sequence[str]) -> dict[str, Any]:
        """Run totals and per-robot metrics (``grants``: the locks granted; ``names``: the robots')."""
        totals: dict[str, Any] = self.metrics.totals()
        totals["robot_collisions"] = self.collisions_total
        totals["lock_grants"] = grants
        totals["payoff"] = round(sum(self.payoff), 6)
        pay = self.payoff
        totals["robots"] = {
            str(j): {"name": name, **self.metrics[j - 1], "payoff": round(pay[j - 1], 6)}
            for j, name in enumerate(names, 1)
        }
        return totals

    def snapshot(self) -> dict[str, Any]:
        """What changes during a run, as JSON data."""
        return {
            "collisions_total": self.collisions_total,
            "payoff": list(self.payoff),
            "last_payoff": list(self.last_payoff),
            "total": array_data(np.asarray(self._total, dtype=np.float64)),
            "contact": array_data(self._contact),
            "colliding": array_data(self._colliding),
            "metrics": array_data(self.metrics.counts),
        }

    def restore(self, data: dict[str, Any], bounds: Bounds = LOOSE) -> None:
        """Write :meth:`snapshot`'s data back (counts and payoffs within ``bounds``).

        Raises:
            CheckpointError: a field that is missing, of another type, dtype or shape, or out of range.
        """
        n, b = self.n, bounds
        self.collisions_total = check_int(
            field(data, "collisions_total", "sim"), "sim.collisions_total", 0, b.count * n
        )
        like = np.asarray(self._total, dtype=np.float64)
        total = from_array(field(data, "total", "sim"), like, "sim.total", lo=-b.payoff, hi=b.payoff)
        for name in ("payoff", "last_payoff"):
            values = field(data, name, "sim")
            if not isinstance(values, list) or len(values) != n:
                raise CheckpointError(f"sim.{name}: expected {n} numbers")
            setattr(
                self, name, [check_num(v, f"sim.{name}[{j}]", -b.payoff, b.payoff) for j, v in enumerate(values, 1)]
            )
        if self.payoff != total.tolist():
            raise CheckpointError("sim.payoff: differs from sim.total (each robot's payoff so far)")
        self._total = total
        self._contact = from_array(field(data, "contact", "sim"), self._contact, "sim.contact")
        colliding = from_array(
            field(data, "colliding", "sim"), self._colliding, "sim.colliding",
            fixed_shape=False, lo=0, hi=n * n - 1, rows=n * n,
        )  # fmt: skip
        if (np.diff(colliding) <= 0).any():
            raise CheckpointError("sim.colliding: expected increasing pair codes")
        self._colliding = colliding
        metrics = field(data, "metrics", "sim")
        self.metrics.counts = from_array(metrics, self.metrics.counts, "sim.metrics", lo=0, hi=b.count)

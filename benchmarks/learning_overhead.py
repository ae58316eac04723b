"""Learning overhead per step: the plain simulation against bidding + bucket brigade + GA.

    python benchmarks/learning_overhead.py [--steps 2000] [--scenario clyde]

Prints µs per step for: the plain simulation (the paper's program, policy priority), the same
with the bid policy and learning frozen, and with credit assignment, GA and covering on.
"""

from __future__ import annotations

import argparse
import json
import time

from mrcps.learning.adaptive import AdaptiveSimulation
from mrcps.learning.ga import GAParams
from mrcps.sim.scenario import load_scenario
from mrcps.sim.simulation import Simulation
from mrcps.sim.timing import measure_rate, ratio


def per_step(make, steps: int) -> float | None:  # type: ignore[no-untyped-def]
    """Microseconds per step of a fresh ``make()`` world run ``steps`` steps (more if too quick to
    measure; ``None`` if still unmeasurable)."""

    def go(n: int) -> float:
        run = make().run
        start = time.perf_counter()
        for _ in run(n):
            pass
        return time.perf_counter() - start

    rate = measure_rate(go, steps)
    return None if rate.per_second is None else 1e6 / rate.per_second


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--scenario", default="clyde")
    args = parser.parse_args()
    sc = load_scenario(args.scenario)
    plain = per_step(lambda: Simulation(sc, seed=0), args.steps)
    frozen = per_step(
        lambda: AdaptiveSimulation(sc, seed=0, learn=False, ga=GAParams(period=0), capacity=4), args.steps
    )
    learning = per_step(lambda: AdaptiveSimulation(sc, seed=0, capacity=4), args.steps)
    print(
        json.dumps(
            {
                "scenario": args.scenario,
                "steps": args.steps,
                "plain_us_per_step": None if plain is None else round(plain, 1),
                "bid_frozen_us_per_step": None if frozen is None else round(frozen, 1),
                "learning_us_per_step": None if learning is None else round(learning, 1),
                "learning_overhead": ratio(learning, plain),
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

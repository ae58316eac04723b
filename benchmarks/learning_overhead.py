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


def per_step(run, steps: int) -> float:  # type: ignore[no-untyped-def]
    start = time.perf_counter()
    for _ in run(steps):
        pass
    return (time.perf_counter() - start) / steps * 1e6


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--scenario", default="clyde")
    args = parser.parse_args()
    sc = load_scenario(args.scenario)
    plain = per_step(Simulation(sc, seed=0).run, args.steps)
    frozen = per_step(AdaptiveSimulation(sc, seed=0, learn=False, ga=GAParams(period=0), capacity=4).run, args.steps)
    learning = per_step(AdaptiveSimulation(sc, seed=0, capacity=4).run, args.steps)
    print(
        json.dumps(
            {
                "scenario": args.scenario,
                "steps": args.steps,
                "plain_us_per_step": round(plain, 1),
                "bid_frozen_us_per_step": round(frozen, 1),
                "learning_us_per_step": round(learning, 1),
                "learning_overhead": round(learning / plain, 2),
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Learning experiments of the README: recovering a broken program, learning from random productions.

For each training seed: ``mrcps learn clyde`` (30 episodes of 600 steps, 4 restarts, capacity 4)
from ``examples/clyde-broken.prs`` and from 12 random productions; then every learned set, the
paper's program and ``clyde-random`` are judged frozen on seeds 100..119 (1,000 steps), seeds no
training or validation run used. Prints one JSON line per training seed and a summary.

    python benchmarks/learning.py [--seeds 0,1,2] [--episodes 30]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from mrcps.learning.adaptive import rules_of
from mrcps.learning.train import evaluate, format_program, train
from mrcps.mrc.program import load_program, parse_program
from mrcps.resources import example_path
from mrcps.sim.scenario import load_scenario
from mrcps.sim.simulation import Simulation

JUDGED = range(100, 120)


def random_baseline(steps: int = 1000) -> float:
    sc = load_scenario("clyde-random")
    scores = []
    for s in JUDGED:
        sim = Simulation(sc, seed=s)
        for _ in sim.run(steps):
            pass
        scores.append(sum(sim.payoff))
    return float(np.mean(scores))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--episodes", type=int, default=30)
    args = parser.parse_args()
    sc = load_scenario("clyde")
    paper = float(np.mean(evaluate(sc, load_program(example_path("clyde.prs")), JUDGED)))
    rand = random_baseline()
    broken_prog = load_program(example_path("clyde-broken.prs"))
    broken = float(np.mean(evaluate(sc, broken_prog, JUDGED)))
    rows = []
    for seed in (int(s) for s in args.seeds.split(",")):
        start = rules_of(broken_prog)
        for r in start:
            r.strength = 10.0
        t = time.perf_counter()
        a = train(sc, restarts=4, episodes=args.episodes, seed=seed, start=[start])
        b = train(sc, restarts=4, episodes=args.episodes, seed=seed, random_count=12)
        row = {"seed": seed, "train_s": round(time.perf_counter() - t, 1)}
        for name, res in (("from_broken", a), ("from_random", b)):
            prog = parse_program(format_program(res.rules[0], 3, capacity=res.capacity))
            row[name] = round(float(np.mean(evaluate(sc, prog, JUDGED))), 1)
        row["gap_closed_from_random"] = round((row["from_random"] - rand) / (paper - rand), 3)
        rows.append(row)
        print(json.dumps(row), flush=True)
    summary = {
        "paper": round(paper, 1),
        "clyde_random": round(rand, 1),
        "broken_unlearned": round(broken, 1),
        "from_broken_mean": round(float(np.mean([r["from_broken"] for r in rows])), 1),
        "from_random_mean": round(float(np.mean([r["from_random"] for r in rows])), 1),
        "gap_closed_from_random_mean": round(float(np.mean([r["gap_closed_from_random"] for r in rows])), 3),
    }
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

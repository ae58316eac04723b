"""XCS speed against the PyPI ``xcs`` package on the 11-multiplexer, in one run.

Both learn for the same number of explore problems with N = 800 (``xcs``: ``MUXProblem``
with 3 address bits and ``max_population_size = 800``; mrcps: ``mux11``, explore problems
only). Prints µs per problem for each and the ratio. Needs ``pip install xcs``.

    python benchmarks/xcs_speed.py [--problems 3000]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from mrcps.xcs.envs import make_env
from mrcps.xcs.params import XCSParams
from mrcps.xcs.runner import _episode
from mrcps.xcs.system import XCS


def ours(problems: int, seed: int = 0) -> float:
    env = make_env("mux11")
    xcs = XCS(11, 2, XCSParams(N=800), seed=seed)
    env.reset(seed=seed)
    start = time.perf_counter()
    for _ in range(problems):
        _episode(xcs, env, True, None)
    return (time.perf_counter() - start) / problems * 1e6


def theirs(problems: int) -> float:
    import xcs
    from xcs.scenarios import MUXProblem

    scenario = MUXProblem(training_cycles=problems, address_size=3)
    algorithm = xcs.XCSAlgorithm()
    algorithm.max_population_size = 800
    model = algorithm.new_model(scenario)
    start = time.perf_counter()
    model.run(scenario, learn=True)
    return (time.perf_counter() - start) / problems * 1e6


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", type=int, default=3000)
    args = parser.parse_args()
    ours(50)  # compile the optional numba helpers first
    a = float(np.median([ours(args.problems, s) for s in range(3)]))
    b = theirs(args.problems)
    print(
        json.dumps(
            {
                "problems": args.problems,
                "mrcps_us_per_problem": round(a, 1),
                "pypi_xcs_us_per_problem": round(b, 1),
                "speedup": round(b / a, 1),
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

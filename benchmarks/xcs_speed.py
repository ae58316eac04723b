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
from collections.abc import Callable

import numpy as np

from mrcps.sim.timing import measure_rate, ratio
from mrcps.xcs.envs import make_env
from mrcps.xcs.params import XCSParams
from mrcps.xcs.runner import _episode
from mrcps.xcs.system import XCS


def ours(problems: int, seed: int = 0) -> float:
    """Seconds of ``problems`` explore problems of mux11."""
    env = make_env("mux11")
    xcs = XCS(11, 2, XCSParams(N=800), seed=seed)
    env.reset(seed=seed)
    start = time.perf_counter()
    for _ in range(problems):
        _episode(xcs, env, True, None)
    return time.perf_counter() - start


def theirs(problems: int) -> float:
    """Seconds of ``problems`` training cycles of the PyPI ``xcs`` package on the 11-multiplexer."""
    import xcs
    from xcs.scenarios import MUXProblem

    scenario = MUXProblem(training_cycles=problems, address_size=3)
    algorithm = xcs.XCSAlgorithm()
    algorithm.max_population_size = 800
    model = algorithm.new_model(scenario)
    start = time.perf_counter()
    model.run(scenario, learn=True)
    return time.perf_counter() - start


def us_per_problem(seconds_of: Callable[[int], float], problems: int) -> float | None:
    """Microseconds per problem (more problems while too quick to measure; ``None`` if still so)."""
    rate = measure_rate(seconds_of, problems)
    return None if rate.per_second is None else 1e6 / rate.per_second


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", type=int, default=3000)
    args = parser.parse_args()
    ours(50)  # compile the optional numba helpers first
    runs = [us_per_problem(lambda n, s=s: ours(n, s), args.problems) for s in range(3)]  # type: ignore[misc]
    measured = [r for r in runs if r is not None]
    a = float(np.median(measured)) if measured else None
    b = us_per_problem(theirs, args.problems)
    print(
        json.dumps(
            {
                "problems": args.problems,
                "mrcps_us_per_problem": None if a is None else round(a, 1),
                "pypi_xcs_us_per_problem": None if b is None else round(b, 1),
                "speedup": ratio(b, a, 1),
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

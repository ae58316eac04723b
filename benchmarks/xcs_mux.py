"""Wilson's multiplexer results with mrcps's XCS, averaged over seeds.

6-multiplexer with N = 400 for 2,500 explore problems and 11-multiplexer with N = 800 for
15,000, ten seeds each, explore and exploit problems alternating; performance is the fraction
correct over the last 50 exploit problems, recorded every 50 explore problems.

    python benchmarks/xcs_mux.py [--seeds 10] [--preset butz-wilson]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from mrcps.xcs.envs import make_env
from mrcps.xcs.params import PRESETS
from mrcps.xcs.runner import run_xcs


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--preset", choices=sorted(PRESETS), default="butz-wilson")
    args = parser.parse_args()
    for env, n, problems in (("mux6", 400, 2500), ("mux11", 800, 15000)):
        curves = []
        for seed in range(args.seeds):
            run = run_xcs(make_env(env), problems, seed=seed, population=n, every=50, params=PRESETS[args.preset])
            curves.append([v for _, v in run.performance])
        mean = np.mean(curves, axis=0)
        points = [i * 50 for i in range(1, len(mean) + 1)]
        first_full = next((p for p, v in zip(points, mean, strict=True) if v >= 0.999), None)
        print(
            json.dumps(
                {
                    "env": env,
                    "preset": args.preset,
                    "N": n,
                    "seeds": args.seeds,
                    "problems": problems,
                    "mean_at_end": round(float(mean[-1]), 4),
                    "first_problem_mean_100pct": first_full,
                    "mean_at": {
                        str(p): round(float(mean[points.index(p)]), 3) for p in points if p % (problems // 5) == 0
                    },
                }
            ),
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

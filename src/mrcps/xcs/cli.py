"""``mrcps xcs ENV``: run XCS on a shipped or any Gymnasium environment.

With ``--json`` the last line is
``{"env": …, "problems": N, "seed": S, "performance": [[problem, value], …], "population": …}``
(``population`` counts macroclassifiers; ``numerosity`` the microclassifiers).
"""

from __future__ import annotations

import argparse
import json
from typing import Any, TextIO

from mrcps.cli_support import progress_bar
from mrcps.errors import ConfigError

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    """Add ``xcs`` to an ``argparse`` subparsers object."""
    p = sub.add_parser("xcs", help="run XCS (Butz & Wilson 2002) on an environment")
    p.add_argument("env", help="mux6, mux11, mux20, mux37, clyde, or module:factory (a Gymnasium environment)")
    p.add_argument("--problems", type=int, default=10000, metavar="N", help="explore problems (default 10000)")
    p.add_argument("--seed", type=int, default=0, metavar="S")
    p.add_argument("--population", type=int, metavar="N", help="N, the population size (default 400)")
    p.add_argument("--every", type=int, default=100, metavar="K", help="record the curve every K problems")
    p.add_argument("--curve", metavar="OUT.png", help="draw the learning curve, PNG/SVG/PDF (render extra)")
    p.add_argument("--csv", action="store_true", help="with --curve: the plotted numbers beside it (OUT.csv)")
    p.add_argument("--json", action="store_true")


def run(args: argparse.Namespace, out: TextIO) -> int:
    """Run ``mrcps xcs``."""
    from mrcps.xcs.envs import make_env
    from mrcps.xcs.runner import run_xcs

    if args.problems < 1 or args.every < 1:
        raise ConfigError("--problems and --every must be >= 1")
    if args.population is not None and args.population < 1:
        raise ConfigError("--population must be >= 1")
    if args.curve:
        from mrcps.sim.figures import check_figure_path

        check_figure_path(args.curve, "--curve")
    env = make_env(args.env)
    with progress_bar(args.problems, "problem") as bar:
        result = run_xcs(
            env,
            args.problems,
            seed=args.seed,
            population=args.population,
            every=args.every,
            progress=(lambda i: bar.update(1)) if bar is not None else None,
        )
    if args.curve:
        from mrcps.sim.figures import xcs_curve

        xcs_curve(result.performance, result.measure, args.curve, env=args.env, csv=args.csv)
    perf = [[i, round(v, 6)] for i, v in result.performance]
    if args.json:
        out.write(
            json.dumps(
                {
                    "env": args.env,
                    "problems": args.problems,
                    "seed": args.seed,
                    "measure": result.measure,
                    "performance": perf,
                    "population": result.xcs.size,
                    "numerosity": result.xcs.numerosity,
                }
            )
            + "\n"
        )
    else:
        out.write(
            f"XCS on {args.env}: {args.problems} explore problems, seed {args.seed}; "
            f"{result.measure} over the last 50 exploit problems:\n"
        )
        for i, v in perf:
            out.write(f"{i:>8} {v:.3f}\n")
        out.write(f"population: {result.xcs.size} macroclassifiers, {result.xcs.numerosity} microclassifiers\n")
    return 0

"""``mrcps xcs ENV``: run XCS on a shipped or any Gymnasium environment.

With ``--json`` the last line is
``{"env": …, "problems": N, "seed": S, "preset": …, "params": {…}, "measure": …,
"performance": [[problem, value], …], "population": …, "numerosity": …}`` (``population``
counts macroclassifiers; ``numerosity`` the microclassifiers; ``optimum`` for Woods2: the mean
shortest path to food).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from typing import Any, TextIO

from mrcps.cli_support import progress_bar
from mrcps.errors import ConfigError

__all__ = ["add_parser", "run"]


def _seed(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {v}")
    return v


def add_parser(sub: Any) -> None:
    """Add ``xcs`` to an ``argparse`` subparsers object."""
    p = sub.add_parser("xcs", help="run XCS (Butz & Wilson 2002) on an environment")
    p.add_argument("env", help="mux6, mux11, mux20, mux37, woods2, clyde, or module:factory (a Gymnasium environment)")
    p.add_argument("--problems", type=int, default=10000, metavar="N", help="explore problems (default 10000)")
    p.add_argument("--seed", type=_seed, default=0, metavar="S", help="an integer >= 0 (default 0)")
    p.add_argument("--population", type=int, metavar="N", help="N, the population size (default 400)")
    p.add_argument(
        "--preset",
        choices=("default", "butz-wilson"),
        default="default",
        help="default: tournament selection and uniform crossover; butz-wilson: the published roulette and two-point",
    )
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set any XCSParams field (repeatable), e.g. --param epsilon_0=0.01 --param selection=roulette",
    )
    p.add_argument("--population-in", metavar="FILE", help="start from this population (.csv or .json)")
    p.add_argument("--population-out", metavar="FILE", help="write the final population (.csv or .json)")
    p.add_argument("--evaluate", action="store_true", help="exploit problems only, no learning (with --population-in)")
    p.add_argument("--every", type=int, default=100, metavar="K", help="record the curve every K problems")
    p.add_argument("--curve", metavar="OUT.png", help="draw the learning curve, PNG/SVG/PDF (render extra)")
    p.add_argument("--csv", action="store_true", help="with --curve: the plotted numbers beside it (OUT.csv)")
    p.add_argument("--json", action="store_true")


def run(args: argparse.Namespace, out: TextIO) -> int:
    """Run ``mrcps xcs``."""
    from mrcps.xcs.envs import make_env
    from mrcps.xcs.params import PRESETS, parse_param
    from mrcps.xcs.population import read_population, write_population
    from mrcps.xcs.runner import run_xcs

    if args.problems < 1 or args.every < 1:
        raise ConfigError("--problems and --every must be >= 1")
    if args.population is not None and args.population < 1:
        raise ConfigError("--population must be >= 1")
    if args.curve:
        from mrcps.sim.figures import check_figure_path

        check_figure_path(args.curve, "--curve")
    if args.evaluate and not args.population_in:
        raise ConfigError("--evaluate needs --population-in FILE (a population to evaluate)")
    params = parse_param(PRESETS[args.preset], args.param)
    if args.population is not None:
        params = dataclasses.replace(params, N=args.population)
    env = make_env(args.env)
    xcs = None
    if args.population_in:
        xcs = read_population(
            args.population_in, int(env.observation_space.n), int(env.action_space.n), params, seed=args.seed
        )

    def warn(message: str) -> None:
        print(message, file=sys.stderr)

    with progress_bar(args.problems, "problem") as bar:
        result = run_xcs(
            env,
            args.problems,
            seed=args.seed,
            params=params,
            every=args.every,
            progress=bar.update if bar is not None else None,
            warn=warn,
            xcs=xcs,
            learn=not args.evaluate,
        )
    optimum = float(env.optimum()) if callable(getattr(env, "optimum", None)) else None
    if args.curve:
        from mrcps.sim.figures import xcs_curve

        xcs_curve(result.performance, result.measure, args.curve, env=args.env, optimum=optimum, csv=args.csv)
    if args.population_out:
        write_population(result.xcs, args.population_out)
    perf = [[i, round(v, 6)] for i, v in result.performance]
    if args.json:
        doc: dict[str, Any] = {
            "env": args.env,
            "problems": args.problems,
            "seed": args.seed,
            "preset": args.preset,
            "params": dataclasses.asdict(params),
            "measure": result.measure,
            "performance": perf,
            "population": result.xcs.size,
            "numerosity": result.xcs.numerosity,
        }
        if optimum is not None:
            doc["optimum"] = round(optimum, 6)
        out.write(json.dumps(doc) + "\n")
    else:
        out.write(
            f"XCS on {args.env}: {args.problems} {'exploit' if args.evaluate else 'explore'} problems, "
            f"seed {args.seed}; {result.measure} over the last 50 exploit problems"
            + (f" (optimum {optimum:.3f})" if optimum is not None else "")
            + ":\n"
        )
        for i, v in perf:
            out.write(f"{i:>8} {v:.3f}\n")
        out.write(f"population: {result.xcs.size} macroclassifiers, {result.xcs.numerosity} microclassifiers\n")
    return 0

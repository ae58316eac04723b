"""How ``mrcps check`` scales with the number of productions when care masks are diverse (issue 21).

``python benchmarks/check_scale.py [P ...] [--repeat K] [--cover-timeout S] [--fleet/--no-fleet] [--json]``

The workload (``diverse_set``, seeded, deterministic for a seed): width 24; per production one
positive condition, plus with probability 1/4 a second positive condition and, independently,
with probability 1/4 a negated one; every bit of every condition is ``*`` with probability 1/2,
else 0 or 1 with probability 1/4 each (so almost every condition has its own care mask: about
``P`` distinct masks); the action is a uniform 24-bit string; two ``external`` lines, each with
8 random care bits (0 or 1) at random places and ``*`` elsewhere. About a third of the
productions never fire.

For each size the set is written as a ``.prs`` file and the real process ``python -m mrcps.cli
check FILE --json --cover-timeout S`` is timed (wall clock and the child's CPU time; the median
of ``--repeat`` processes). Beside it, in this process, the dead-production analysis alone
(:func:`mrcps.analysis.check.blocking_conditions`, the median of ``--repeat`` calls). The fleet
benchmark's set (16,320 productions, 16 care masks, ``mrcps.bench.fleet_workload``) is timed
the same way, as the common case. Figures are printed, never asserted; see README.md beside
this file.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from mrcps.analysis.check import blocking_conditions
from mrcps.production import Condition, Production, ProductionSet
from mrcps.rulefile import format_rules

SIZES = (12_500, 25_000, 50_000, 100_000)
WIDTH = 24


def _pattern(rng: np.random.Generator, width: int) -> str:
    """A condition pattern: each bit ``*`` with probability 1/2, else 0 or 1."""
    return "".join("*01"[k] for k in rng.choice(3, size=width, p=[0.5, 0.25, 0.25]))


def diverse_set(count: int, seed: int = 21, width: int = WIDTH) -> ProductionSet:
    """The issue's workload: ``count`` productions with (almost) one care mask each (see the module)."""
    rng = np.random.default_rng(seed)
    prods = []
    for i in range(count):
        conds = [Condition(_pattern(rng, width))]
        if rng.random() < 0.25:
            conds.append(Condition(_pattern(rng, width)))
        if rng.random() < 0.25:
            conds.append(Condition(_pattern(rng, width), negated=True))
        action = format(int(rng.integers(1 << width)), f"0{width}b")
        prods.append(Production(tuple(conds), action, f"p{i}"))
    externals = []
    for _ in range(2):
        chars = ["*"] * width
        for b in rng.choice(width, size=8, replace=False):
            chars[int(b)] = "01"[int(rng.integers(2))]
        externals.append("".join(chars))
    return ProductionSet(tuple(prods), width, externals=tuple(externals))


def fleet_set() -> ProductionSet:
    """The fleet benchmark's 16,320 productions (16 care masks)."""
    from mrcps.bench import fleet_workload

    return fleet_workload().productions


def _time_cli(path: Path, cover_timeout: float, repeat: int) -> dict[str, Any]:
    walls, cpus, report = [], [], None
    for _ in range(repeat):
        before = os.times()
        start = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-m", "mrcps.cli", "check", str(path), "--json", "--cover-timeout", str(cover_timeout)],
            capture_output=True,
            text=True,
            check=False,
        )
        walls.append(time.perf_counter() - start)
        after = os.times()
        cpus.append((after.children_user - before.children_user) + (after.children_system - before.children_system))
        if done.returncode not in (0, 1):
            raise RuntimeError(f"mrcps check exited {done.returncode}: {done.stderr.strip()}")
        report = json.loads(done.stdout)
    assert report is not None
    return {
        "cli_wall_s": round(statistics.median(walls), 3),
        "cli_cpu_s": round(statistics.median(cpus), 3),
        "never_fire": len(report["never_fire"]),
        "cover": report["cover"],
    }


def _time_analysis(ps: ProductionSet, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.process_time()
        blocking_conditions(ps, ps.externals)
        times.append(time.process_time() - start)
    return round(statistics.median(times), 3)


def measure(name: str, ps: ProductionSet, cover_timeout: float, repeat: int, directory: Path) -> dict[str, Any]:
    """One row: the ``mrcps check`` process and the dead-production analysis on ``ps``."""
    path = directory / f"{name}.prs"
    path.write_text(format_rules(ps), encoding="utf-8")
    masks = {c.mask for p in ps for c in p.conditions if not c.negated}
    row: dict[str, Any] = {"workload": name, "productions": len(ps), "width": ps.width, "care_masks": len(masks)}
    row["analysis_cpu_s"] = _time_analysis(ps, repeat)
    row.update(_time_cli(path, cover_timeout, repeat))
    return row


def build_parser() -> argparse.ArgumentParser:
    """The command line."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("sizes", nargs="*", type=int, default=list(SIZES), help="production counts")
    p.add_argument("--repeat", type=int, default=3, help="processes (and analysis calls) per size; median")
    p.add_argument("--cover-timeout", type=float, default=0.5, help="check's --cover-timeout (default 0.5 s)")
    p.add_argument("--fleet", action=argparse.BooleanOptionalAction, default=True, help="also the fleet set")
    p.add_argument("--seed", type=int, default=21)
    p.add_argument("--json", action="store_true", help="one JSON object per line")
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its table."""
    args = build_parser().parse_args(argv)
    versions = f"python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}"
    if not args.json:
        print(f"# {versions}, --cover-timeout {args.cover_timeout}, median of {args.repeat}")
        print(
            "| workload | productions | care masks | never fire | analysis CPU s "
            "| `mrcps check` wall s | CPU s | cover |"
        )
        print("|---|---:|---:|---:|---:|---:|---:|---|")
    work: list[tuple[str, Callable[[], ProductionSet]]] = [
        (f"diverse-{n}", functools.partial(diverse_set, n, args.seed)) for n in args.sizes
    ]
    if args.fleet:
        work.append(("fleet", fleet_set))
    with tempfile.TemporaryDirectory() as tmp:
        for name, make in work:
            row = measure(name, make(), args.cover_timeout, args.repeat, Path(tmp))
            if args.json:
                print(json.dumps({**row, "versions": versions}), flush=True)
            else:
                print(
                    f"| {row['workload']} | {row['productions']:,} | {row['care_masks']:,} | {row['never_fire']:,} "
                    f"| {row['analysis_cpu_s']} | {row['cli_wall_s']} | {row['cli_cpu_s']} | {row['cover']} |",
                    flush=True,
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())

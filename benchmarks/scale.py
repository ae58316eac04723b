"""The scale benchmark: the Clyde program on r robots at constant density (``mrcps bench scale``).

``python benchmarks/scale.py [R ...] [--seconds S] [--json]`` prints one row per robot count:
robot-steps/s, set-up seconds, peak traced memory, and how a robot-step's time splits between
the simulated world and the multi-robot production system. Figures are printed, never asserted;
see README.md beside this file.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from mrcps.sim.scale import ROBOTS, measure_scale


def build_parser() -> argparse.ArgumentParser:
    """The command line."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("robots", nargs="*", type=int, default=list(ROBOTS), help="robot counts (perfect squares)")
    p.add_argument("--seconds", type=float, default=5.0, help="time budget per robot count (default 5)")
    p.add_argument("--steps", type=int, default=1000, help="at most this many steps per robot count")
    p.add_argument("--json", action="store_true", help="one JSON object per line")
    return p


def cli_figure(m: dict[str, Any]) -> str:
    """The ``mrcps sim`` rate as the table prints it, or ``unmeasurable (reason)``."""
    rate = m["cli_robot_steps_per_s"]
    if rate is None:
        return f"unmeasurable ({m['unmeasurable']['cli_robot_steps_per_s']})"
    return f"{rate:,.0f}"


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its table."""
    args = build_parser().parse_args(argv)
    if not args.json:
        print(
            "| robots | robot-steps/s | µs / robot-step | CPU µs | world µs | system µs | set-up s | peak MB | steps "
            "| `mrcps sim` robot-steps/s | `mrcps sim` start-up s |"
        )
        print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in args.robots:
        m = measure_scale(r, seconds=args.seconds, max_steps=args.steps)
        if args.json:
            print(json.dumps(m), flush=True)
        else:
            print(
                f"| {r:,} | {m['robot_steps_per_s']:,.0f} | {m['us_per_robot_step']} | {m['cpu_us_per_robot_step']} "
                f"| {m['world_us_per_robot_step']} "
                f"| {m['system_us_per_robot_step']} | {m['setup_s']} | {m['peak_mb']} | {m['steps']} "
                f"| {cli_figure(m)} | {m['cli_startup_s']} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())

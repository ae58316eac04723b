"""The scale workload: the Clyde program on r robots at constant density (``mrcps bench scale``).

The ``clyde`` scenario has one robot in a 100 × 100 arena of 2 × 2 quadrants with 6 humans,
6 ducks, 8 rats and one elephant. At r robots (r a perfect square) the arena is
``100·√r`` on a side, cut into ``2√r × 2√r`` quadrants, and every occupant count is
multiplied by r, so each robot sees, on average, the world the paper's one robot sees.
The scenario is written as a TOML file and run by :class:`~mrcps.sim.simulation.Simulation`,
the path ``mrcps sim FILE.toml`` takes.

Examples:
    >>> "rats = 32" in scale_scenario_text(4)
    True
"""

from __future__ import annotations

import math
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path
from typing import Any

from mrcps.errors import ConfigError
from mrcps.resources import example_path
from mrcps.sim.timing import Rate, measure_rate

__all__ = ["ROBOTS", "measure_scale", "scale_scenario_text"]

#: robot counts measured by ``mrcps bench scale``
ROBOTS = (16, 64, 256, 1024)


def scale_scenario_text(robots: int, *, steps: int = 1000, seed: int = 0) -> str:
    """A scenario file: the Clyde program on ``robots`` robots at the ``clyde`` scenario's density.

    Raises:
        ConfigError: ``robots`` is not a positive perfect square.
    """
    side = math.isqrt(robots)
    if robots < 1 or side * side != robots:
        raise ConfigError(f"the scale workload needs a perfect square number of robots, got {robots}")
    program = example_path("clyde.prs").resolve().as_posix()
    return "\n".join(
        [
            "[scenario]",
            f'name = "scale-{robots}"',
            f"steps = {steps}",
            f"seed = {seed}",
            "",
            "[world]",
            f"width = {100.0 * side}",
            f"height = {100.0 * side}",
            f"grid = [{2 * side}, {2 * side}]",
            f"humans = {6 * robots}",
            f"ducks = {6 * robots}",
            f"rats = {8 * robots}",
            f"elephants = {robots}",
            "",
            "[[robot]]",
            'name = "bot"',
            f'program = "{program}"',
            f"count = {robots}",
            "",
        ]
    )


def _timed(sim: Any, name: str, spent: dict[str, float]) -> None:
    inner = getattr(sim, name)

    def wrapper(*args: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return inner(*args)
        finally:
            spent["world"] += time.perf_counter() - t0

    setattr(sim, name, wrapper)


def measure_scale(robots: int, *, seconds: float = 3.0, max_steps: int = 1000, seed: int = 0) -> dict[str, Any]:
    """Set up and run the scale scenario for ``robots`` robots; time, memory and breakdown.

    The world's share is the time inside the simulation's ``post``/``read`` and the robots'
    surroundings queries (``nearest_in_cone``, ``graspable``, ``motion_blocked``); the rest of
    a step is the multi-robot production system.

    Returns:
        ``robots``, ``setup_s``, ``steps``, ``robot_steps_per_s``, ``us_per_robot_step`` (wall clock),
        ``cpu_us_per_robot_step`` (this process's CPU time, less sensitive to a busy machine),
        ``world_us_per_robot_step``, ``system_us_per_robot_step`` and ``peak_mb`` (traced
        Python allocations during set-up and 2 steps, measured in a second run).
    """
    from mrcps.sim.scenario import load_scenario
    from mrcps.sim.simulation import Simulation

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"scale-{robots}.toml"
        path.write_text(scale_scenario_text(robots, steps=max_steps, seed=seed))
        t0 = time.perf_counter()
        sim = Simulation(load_scenario(path), seed=seed)
        setup = time.perf_counter() - t0
        spent = {"world": 0.0}
        for name in ("post", "read", "nearest_in_cone", "graspable", "motion_blocked"):
            _timed(sim, name, spent)
        steps, t0, c0 = 0, time.perf_counter(), time.process_time()
        for record in sim.run(max_steps):
            steps = record.step
            if steps >= 3 and time.perf_counter() - t0 >= seconds:
                break
        elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
        tracemalloc.start()
        mem = Simulation(load_scenario(path), seed=seed)
        for _ in mem.run(2):
            pass
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        cli_rate, startup = _cli_rate(path, robots, max(1, steps))
    rs = max(1, steps) * robots
    return {
        "workload": "scale",
        "robots": robots,
        "setup_s": round(setup, 3),
        "steps": steps,
        "robot_steps_per_s": round(rs / elapsed, 1),
        "us_per_robot_step": round(1e6 * elapsed / rs, 2),
        "cpu_us_per_robot_step": round(1e6 * cpu / rs, 2),
        "world_us_per_robot_step": round(1e6 * spent["world"] / rs, 2),
        "system_us_per_robot_step": round(1e6 * (elapsed - spent["world"]) / rs, 2),
        "peak_mb": round(peak / 2**20, 1),
        "cli_robot_steps_per_s": None if cli_rate.per_second is None else round(robots * cli_rate.per_second, 1),
        "cli_startup_s": round(startup, 3),
    } | ({"unmeasurable": {"cli_robot_steps_per_s": cli_rate.reason}} if cli_rate.reason else {})


def _cli_rate(path: Path, robots: int, steps: int) -> tuple[Rate, float]:
    """Steps/s of the real ``mrcps sim FILE.toml --steps N`` process, its start-up (the same
    command with ``--steps 0``: imports, parsing, set-up) subtracted and reported apart; more steps
    when the difference is too short to measure, else unmeasurable (:mod:`mrcps.sim.timing`)."""

    def wall(n: int) -> float:
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "mrcps.cli", "sim", str(path), "--steps", str(n), "--json"],
            check=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        return time.perf_counter() - t0

    startup = min(wall(0) for _ in range(2))
    return measure_rate(lambda n: wall(n) - startup, steps, min_seconds=0.05, max_work=100 * steps), startup

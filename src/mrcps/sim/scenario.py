"""Scenarios: a world, a multi-robot system and a run length, in one TOML file.

A scenario file has the ``[system]`` and ``[[robot]]`` tables of a system file
(:mod:`mrcps.mrc.config`) plus::

    [scenario]
    name = "clyde"
    steps = 1000          # default run length
    seed = 0              # default seed

    [world]               # any field of mrcps.sim.world.WorldConfig
    grid = [2, 2]
    rats = 5
    locks = false

    [payoff]              # weights on metric changes (see mrcps.sim.metrics)
    rats_caught = 10.0

Built-in scenarios (``mrcps sim NAME``) are shipped in ``examples/scenarios``:
``clyde``, ``clyde-random``, ``fleet``, ``fleet-motion`` (the paper's lock rule), ``fleet-nolock``
and ``relay``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from mrcps.errors import ConfigError
from mrcps.mrc.config import SystemConfig, parse_system_tables, read_toml
from mrcps.mrc.program import RobotProgram, load_program
from mrcps.resources import example_path
from mrcps.sim.locks import needed_payload
from mrcps.sim.metrics import METRICS, PayoffFunction
from mrcps.sim.world import WorldConfig

__all__ = ["BUILTIN", "Scenario", "load_scenario"]

BUILTIN = ("clyde", "clyde-random", "fleet", "fleet-motion", "fleet-nolock", "relay")


@dataclass
class Scenario:
    """A parsed scenario."""

    name: str
    path: Path
    steps: int
    seed: int
    world: WorldConfig
    system: SystemConfig
    payoff: PayoffFunction = field(default_factory=PayoffFunction)

    def with_program(self, program: RobotProgram) -> Scenario:
        """The scenario with ``program`` in place of each program-driven robot's (first) program.

        The other programs a robot's program combines (the fleet's lock productions) stay; the
        program's ``policy`` and ``capacity`` headers become the system's. This is what
        ``mrcps sim --program``, ``mrcps explain --program`` and a learned set's evaluation run.

        Raises:
            ConfigError: the program's payload differs from a combined program's, or a label clashes.
        """
        robots = []
        for spec in self.system.robots:
            if spec.controller != "program":
                robots.append(spec)
                continue
            rest = [load_program(p) for p in spec.program.path.split("+")[1:]]
            robots.append(replace(spec, program=program.combine(*rest) if rest else program))
        options = dict(self.system.options)
        if program.policy:
            options["policy"] = program.policy
        if program.capacity:
            options["capacity"] = program.capacity
        return replace(self, system=replace(self.system, robots=robots, options=options))


def _world(table: Any, path: Path) -> WorldConfig:
    if not isinstance(table, dict):
        raise ConfigError(f"{path}: world: expected a table")
    known = {f.name: f for f in fields(WorldConfig)}
    values: dict[str, Any] = {}
    default = WorldConfig()
    for key, value in table.items():
        if key not in known:
            raise ConfigError(f"{path}: world.{key}: unknown key (expected one of {', '.join(sorted(known))})")
        expected = getattr(default, key)
        if key == "grid":
            if not (isinstance(value, list) and len(value) == 2 and all(type(v) is int for v in value)):
                raise ConfigError(f"{path}: world.grid: expected two integers, got {value!r}")
            value = (value[0], value[1])
        elif isinstance(expected, bool):
            if not isinstance(value, bool):
                raise ConfigError(f"{path}: world.{key}: expected true or false, got {value!r}")
        elif isinstance(expected, int):
            if type(value) is not int:
                raise ConfigError(f"{path}: world.{key}: expected an integer, got {value!r}")
        elif isinstance(expected, float):
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"{path}: world.{key}: expected a number, got {value!r}")
            value = float(value)
        values[key] = value
    try:
        return WorldConfig(**values).check()
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name, or a scenario file.

    Raises:
        ConfigError: an unknown name, or a problem in the file (naming file and key).
    """
    text = str(name_or_path)
    if text in BUILTIN:
        path = example_path(f"scenarios/{text}.toml")
    elif text.endswith(".toml"):
        path = Path(text)
    else:
        raise ConfigError(f"unknown scenario {text!r}: expected one of {', '.join(BUILTIN)} or a .toml file")
    data = read_toml(path)
    unknown = set(data) - {"scenario", "world", "system", "robot", "payoff"}
    if unknown:
        raise ConfigError(f"{path}: {sorted(unknown)[0]}: unknown table")
    head = data.get("scenario", {})
    if not isinstance(head, dict) or set(head) - {"name", "steps", "seed"}:
        raise ConfigError(f"{path}: scenario: expected a table with name, steps and seed")
    steps, seed = head.get("steps", 1000), head.get("seed", 0)
    if type(steps) is not int or steps < 0:
        raise ConfigError(f"{path}: scenario.steps: expected an integer >= 0, got {steps!r}")
    if type(seed) is not int:
        raise ConfigError(f"{path}: scenario.seed: expected an integer, got {seed!r}")
    world = _world(data.get("world", {}), path)
    n_robots = sum(int(r.get("count", 1)) for r in data.get("robot", []) if isinstance(r, dict))
    # payload bits are reserved only for what the scenario turns on: the supervisor's messages need
    # room for an addressee, a type and a quadrant; the paper's one robot (no locks, no motion
    # detector) keeps its 3-bit payload, so its camera messages are the paper's
    supervisor = world.locks or world.motion_detector
    min_payload = needed_payload(world.quadrants, max(1, n_robots)) if supervisor else 1
    system = parse_system_tables(data, path, min_payload=min_payload)

    payoff = PayoffFunction.from_table(data.get("payoff", {}), f"{path}: payoff", METRICS)
    return Scenario(str(head.get("name", path.stem)), path, steps, seed, world, system, payoff)

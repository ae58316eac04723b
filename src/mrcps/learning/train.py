"""Learning runs (``mrcps learn``) and frozen evaluation of a learned program.

An episode is one run of the scenario (600 steps unless told otherwise) on its own seed; the
robots' rules, with their strengths, carry over from episode to episode. The learned set is
written as a robot-relative ``.prs`` file with strengths and a header naming its policy
(``bid``) and capacity, so ``mrcps sim SCENARIO --program FILE`` judges it exactly as trained.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from mrcps.learning.adaptive import AdaptiveSimulation, program_of, random_rules, rules_of
from mrcps.learning.bidding import BidParams
from mrcps.learning.ga import GAParams, Rule
from mrcps.mrc.program import RobotProgram, load_program
from mrcps.rulefile import format_production
from mrcps.sim.scenario import Scenario
from mrcps.sim.simulation import Simulation

__all__ = ["TrainResult", "evaluate", "format_program", "train", "with_program"]


@dataclass
class TrainResult:
    """Learned rules per robot and the payoff of every episode."""

    rules: list[list[Rule]]
    curve: list[float]
    capacity: int | None


def with_program(scenario: Scenario, program: RobotProgram) -> Scenario:
    """The scenario with ``program`` in place of each program-driven robot's (first) program; the
    other programs it combines (the fleet's lock productions) stay; the program's ``policy`` and
    ``capacity`` headers become the system's."""
    robots = []
    for spec in scenario.system.robots:
        if spec.controller != "program":
            robots.append(spec)
            continue
        rest = [load_program(p) for p in spec.program.path.split("+")[1:]]
        robots.append(replace(spec, program=program.combine(*rest) if rest else program))
    options = dict(scenario.system.options)
    if program.policy:
        options["policy"] = program.policy
    if program.capacity:
        options["capacity"] = program.capacity
    system = replace(scenario.system, robots=robots, options=options)
    return replace(scenario, system=system)


def train(
    scenario: Scenario,
    *,
    episodes: int,
    seed: int = 0,
    start: list[list[Rule]] | None = None,
    random_count: int | None = None,
    episode_steps: int = 600,
    capacity: int | None = 4,
    ga: GAParams | None = None,
    bids: BidParams | None = None,
    progress: Callable[[int, float], None] | None = None,
) -> TrainResult:
    """Train the scenario's robots for ``episodes`` episodes (seeds ``seed * 100003 + e``).

    Args:
        start: initial rules per robot (default: the scenario's programs, or random ones).
        random_count: start each robot from this many random productions instead.
    """
    rules = copy.deepcopy(start) if start is not None else None
    if random_count is not None:
        probe = AdaptiveSimulation(scenario, seed=seed, capacity=capacity)
        rng = np.random.default_rng(seed)
        rules = [random_rules(random_count, probe.payload[j], probe._actions[j], rng) for j in range(len(probe.rules))]
    curve = []
    for e in range(episodes):
        run = AdaptiveSimulation(scenario, rules, seed=seed * 100003 + e, ga=ga, bids=bids, capacity=capacity)
        for _ in run.run(episode_steps):
            pass
        rules = run.rules
        curve.append(float(sum(run.sim.payoff)))
        if progress is not None:
            progress(e, curve[-1])
    assert rules is not None
    return TrainResult(rules, curve, capacity)


def format_program(rules: Sequence[Rule], payload: int, *, capacity: int | None, policy: str = "bid") -> str:
    """A learned set as ``.prs`` text with a header naming its width, policy and capacity."""
    program = program_of(rules, payload, capacity=capacity, policy=policy)
    ps = program.relative_set()
    lines = [f"# learned by mrcps learn: {len(rules)} productions", f"width {payload + 2}"]
    if capacity is not None:
        lines.append(f"capacity {capacity}")
    lines.append(f"policy {policy}")
    if ps is None:  # references: print the raw texts
        for r in rules:
            lines.append(f"{r.label}: {', '.join(r.conditions)} / {r.action} strength={round(r.strength, 6)!r}")
    else:
        lines += [format_production(p) for p in ps]
    return "\n".join(lines) + "\n"


def evaluate(scenario: Scenario, program: RobotProgram, seeds: Sequence[int], steps: int = 1000) -> list[float]:
    """Payoff of ``program`` on each seed with learning frozen (as ``mrcps sim --program``)."""
    sc = with_program(scenario, program)
    out = []
    for s in seeds:
        sim = Simulation(sc, seed=s)
        for _ in sim.run(steps):
            pass
        out.append(float(sum(sim.payoff)))
    return out


def rules_from_file(path: str) -> list[Rule]:
    """Rules from a robot-relative program file."""
    return rules_of(load_program(path))

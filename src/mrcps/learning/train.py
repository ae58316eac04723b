"""Learning runs (``mrcps learn``) and frozen evaluation of a learned program.

An episode is one run of the scenario (600 steps unless told otherwise) on its own seed; the
robots' rules, with their strengths, carry over from episode to episode. The learned set is
written as a robot-relative ``.prs`` file with strengths and a header naming its policy
(``bid``) and capacity, so ``mrcps sim SCENARIO --program FILE`` judges it exactly as trained.

The GA can breed copies of a production (the same conditions, as a set, and action); a written
set never holds them: :func:`distinct_rules` keeps one of each, and the validation judges the
set as it will be written. The starting set is validated too (episode 0), so a run that finds
nothing better says so (:attr:`TrainResult.improved`) and returns the starting set.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from mrcps.learning.adaptive import AdaptiveSimulation, program_of, random_rules
from mrcps.learning.bidding import BidParams
from mrcps.learning.ga import GAParams, Rule
from mrcps.mrc.program import RobotProgram
from mrcps.mrc.tags import SECONDARY, SECONDARY_BITS
from mrcps.rulefile import format_production
from mrcps.sim.scenario import Scenario
from mrcps.sim.simulation import Simulation

__all__ = [
    "LearnedProgram",
    "TrainResult",
    "distinct_rules",
    "evaluate",
    "format_program",
    "learned_program",
    "train",
    "train_once",
]


@dataclass
class TrainResult:
    """Learned rules per robot, the payoff of every episode, and the validation record.

    ``rules`` is the snapshot that scored best on the validation seeds (frozen), which are
    disjoint from the seeds a learned set is judged on.

    Attributes:
        best_episode: the episode after which ``rules`` was taken (0: the starting set).
        best_validation: its mean validation payoff.
        restart: the restart it came from, 1 to ``restarts`` (restart ``r`` runs on seed
            ``seed * 1000 + r - 1``).
    """

    rules: list[list[Rule]]
    curve: list[float]
    capacity: int | None
    validation: list[tuple[int, float]]
    best_episode: int | None = None
    best_validation: float | None = None
    restart: int = 1

    @property
    def improved(self) -> bool:
        """Whether a learned snapshot beat the starting set on the validation seeds."""
        return self.best_episode != 0


def _key(rule: Rule) -> tuple[frozenset[str], str]:
    return frozenset(rule.conditions), rule.action


def distinct_rules(rules: Sequence[Rule]) -> tuple[list[Rule], int]:
    """``rules`` with one production per (conditions as a set, action), and how many were dropped.

    Of each group of copies the one kept is protected if any is, else the strongest (the first
    on ties); it stands where the group first appears.

    Examples:
        >>> kept, merged = distinct_rules([Rule(["00*"], "101", "a", 1.0), Rule(["00*"], "101", "b", 3.0)])
        >>> [r.label for r in kept], merged
        (['b'], 1)
    """
    best: dict[tuple[frozenset[str], str], Rule] = {}
    for r in rules:
        k = _key(r)
        held = best.get(k)
        if held is None or (r.protected, r.strength) > (held.protected, held.strength):
            best[k] = r
    return list(best.values()), len(rules) - len(best)


def train(
    scenario: Scenario,
    *,
    restarts: int = 1,
    **kwargs: Any,
) -> TrainResult:
    """Train ``restarts`` times (seeds ``seed * 1000 + r``) and keep the best-validated result.

    Independent restarts with model selection on the validation seeds make learning reliable
    where a single run of the bucket brigade and the GA may converge on a poor set. Other
    arguments are those of :func:`train_once`.
    """
    seed = int(kwargs.pop("seed", 0))
    results = [train_once(scenario, seed=seed * 1000 + r, **kwargs) for r in range(max(1, restarts))]
    restart = max(range(len(results)), key=lambda r: max((v for _, v in results[r].validation), default=float("-inf")))
    best = results[restart]
    return TrainResult(
        best.rules,
        [v for res in results for v in res.curve],
        best.capacity,
        [(e, v) for res in results for e, v in res.validation],
        best.best_episode,
        best.best_validation,
        restart + 1,
    )


def train_once(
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
    validate_every: int = 2,
    validation_seeds: Sequence[int] | None = None,
    judges: Sequence[Callable[..., dict[int, float]]] = (),
) -> TrainResult:
    """Train the scenario's robots for ``episodes`` episodes (seeds ``seed * 100003 + e``).

    Every ``validate_every`` episodes (and before the first: the starting set) the current rules
    are judged frozen on the validation seeds (default ``10**6 + 5 * seed + k`` for k < 5, far
    from the seeds a learned set is judged on); the best snapshot is returned, the starting set
    unless a later one scores strictly higher.

    Args:
        start: initial rules per robot (default: the scenario's programs, or random ones).
        random_count: start each robot from this many random productions instead.
    """
    rules = copy.deepcopy(start) if start is not None else None
    if random_count is not None:
        probe = AdaptiveSimulation(scenario, seed=seed, capacity=capacity)
        rng = np.random.default_rng(seed)
        rules = [random_rules(random_count, probe.payload[j], probe.actions[j], rng) for j in range(len(probe.rules))]
    elif rules is None and validate_every:  # the scenario's programs, as episode 0 would read them
        rules = AdaptiveSimulation(scenario, seed=seed, capacity=capacity).rules
    val_seeds = list(validation_seeds) if validation_seeds is not None else [10**6 + 5 * seed + k for k in range(5)]
    curve: list[float] = []
    validation: list[tuple[int, float]] = []
    best: tuple[float, int, list[list[Rule]]] | None = None

    def validate(e: int, current: list[list[Rule]]) -> None:
        nonlocal best
        score = _frozen_score(scenario, current, capacity, val_seeds, episode_steps)
        validation.append((e, score))
        if best is None or score > best[0]:
            best = (score, e, copy.deepcopy(current))

    if validate_every and rules is not None:
        validate(0, rules)
    for e in range(episodes):
        run = AdaptiveSimulation(scenario, rules, seed=seed * 100003 + e, ga=ga, bids=bids, capacity=capacity)
        run.sim.judges += list(judges)  # expert advice shapes what is learned (not the validation)
        for _ in run.run(episode_steps):
            pass
        rules = run.rules
        curve.append(float(sum(run.sim.payoff)))
        if validate_every and (e + 1) % validate_every == 0:
            validate(e + 1, rules)
        if progress is not None:
            progress(e, curve[-1])
    assert rules is not None
    if best is None:
        return TrainResult(rules, curve, capacity, validation, episodes)
    return TrainResult(best[2], curve, capacity, validation, best[1], best[0])


def _frozen_score(
    scenario: Scenario, rules: list[list[Rule]] | None, capacity: int | None, seeds: Sequence[int], steps: int
) -> float:
    """Mean payoff of the rules (robot 1's, for every robot) judged frozen as ``mrcps sim --program``."""
    if rules is None:
        return float("-inf")
    payload = max(1, len(rules[0][0].action) - SECONDARY_BITS) if rules[0] else 3
    program = program_of(distinct_rules(rules[0])[0], payload, capacity=capacity, policy="bid")  # as written
    return float(np.mean(evaluate(scenario, program, seeds, steps)))


class LearnedProgram(NamedTuple):
    """A learned set written as a program (:func:`learned_program`).

    Attributes:
        text: the ``.prs`` text.
        rules: the productions written (each once).
        merged: how many copies of them were merged (:func:`distinct_rules`).
    """

    text: str
    rules: list[Rule]
    merged: int


def learned_program(
    rules: Sequence[Rule], payload: int, *, capacity: int | None, policy: str = "bid"
) -> LearnedProgram:
    """A learned set as ``.prs`` text with a header naming its width, policy and capacity, and
    what was written: copies of a production are written once (:func:`distinct_rules`).

    Args:
        rules: the learned productions (copies allowed).
        payload: the payload width.
        capacity: the list capacity the header names (``None``: none).
        policy: the policy the header names.
    """
    kept, merged = distinct_rules(rules)
    program = program_of(kept, payload, capacity=capacity, policy=policy)
    ps = program.relative_set()
    also = f" ({merged} duplicate{'s' if merged != 1 else ''} merged)" if merged else ""
    lines = [f"# learned by mrcps learn: {len(kept)} productions{also}", f"width {program.width}"]
    if capacity is not None:
        lines.append(f"capacity {capacity}")
    lines.append(f"policy {policy}")
    lines.append(f"external {SECONDARY['external']}{'*' * payload}  # what the robot's camera posts (paper §3.2)")
    if ps is None:  # references: print the raw texts
        for r in kept:
            lines.append(f"{r.label}: {', '.join(r.conditions)} / {r.action} strength={round(r.strength, 6)!r}")
    else:
        lines += [format_production(p) for p in ps]
    return LearnedProgram("\n".join(lines) + "\n", kept, merged)


def format_program(rules: Sequence[Rule], payload: int, *, capacity: int | None, policy: str = "bid") -> str:
    """A learned set as ``.prs`` text with a header naming its width, policy and capacity
    (:func:`learned_program`'s text).

    Copies of a production are written once (:func:`distinct_rules`).
    """
    return learned_program(rules, payload, capacity=capacity, policy=policy).text


def evaluate(scenario: Scenario, program: RobotProgram, seeds: Sequence[int], steps: int = 1000) -> list[float]:
    """Payoff of ``program`` on each seed with learning frozen (as ``mrcps sim --program``)."""
    sc = scenario.with_program(program)
    out = []
    for s in seeds:
        sim = Simulation(sc, seed=s)
        for _ in sim.run(steps):
            pass
        out.append(float(sum(sim.payoff)))
    return out

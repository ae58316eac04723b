"""A simulation whose robots' productions learn: bidding, the bucket brigade, the GA, covering.

Credit assignment (the bucket brigade, paper §V item 2, in Holland's and Goldberg's form), per step:

* every satisfied production bids; the ``bid`` policy keeps the highest effective bids;
* each **winner** (a satisfied production whose message is on the new list) pays its bid to the
  productions that posted the messages that satisfied its conditions, split equally among those
  suppliers; a share owed to an external (camera or supervisor) message is paid to nobody and
  counted in :attr:`AdaptiveSimulation.to_environment`;
* every bidder pays the bid tax, every production the life tax;
* the step's **payoff** for a robot goes to its winners of that step, in equal shares (none when
  it has no winner: counted in :attr:`AdaptiveSimulation.unassigned`).

So within credit assignment strength is conserved: what leaves one production arrives at another,
is taxed, or goes to the environment, and only payoff brings new strength. Strengths never go
below zero (the difference is counted in :attr:`AdaptiveSimulation.floored`). The documented
exceptions are the GA's offspring and covering, which create strength.

Learning runs no loop of its own: the simulation runs (the one run loop, :class:`mrcps.system.Run`)
with the ``bid`` policy, and the learner *observes* each step's record (which productions were
satisfied, which list they made) and assigns credit; it gives the multi-robot system the new
strengths (:meth:`~mrcps.mrc.system.MRCSystem.set_strengths`) and the GA's new programs
(:meth:`~mrcps.mrc.system.MRCSystem.set_program`) through its public methods.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from mrcps.learning.bidding import BidParams, bid, specificity
from mrcps.learning.ga import GAParams, Rule, breed, cover, crowding_victim
from mrcps.mrc.program import RobotProgram
from mrcps.mrc.system import MRCStepRecord
from mrcps.mrc.tags import SECONDARY
from mrcps.rulefile import RawProduction
from mrcps.sim.scenario import Scenario
from mrcps.sim.simulation import Simulation
from mrcps.trace import StepRecord

__all__ = ["AdaptiveSimulation", "program_of", "random_rules", "rules_of"]

ENV = object()


def rules_of(program: RobotProgram) -> list[Rule]:
    """A program's productions as learning rules (strengths, protection and source kept)."""
    return [
        Rule(list(raw.conditions), raw.action, label, raw.strength, raw.protected, raw.source)
        for raw, label in zip(program.productions, program.labels, strict=True)
    ]


def program_of(
    rules: Sequence[Rule],
    payload: int,
    *,
    capacity: int | None = None,
    policy: str | None = None,
    path: str = "<learned>",
) -> RobotProgram:
    """Rules back into a robot-relative program."""
    raws = tuple(
        RawProduction(tuple(r.conditions), r.action, r.label, 0, round(r.strength, 6), n, r.source, r.protected)
        for n, r in enumerate(rules, 1)
    )
    return RobotProgram(raws, payload, capacity, policy, (), path)


def random_rules(
    count: int, payload: int, actions: Sequence[str], rng: np.random.Generator, strength: float = 10.0
) -> list[Rule]:
    """``count`` random productions: a random external or control condition, a random command action."""
    out = []
    for n in range(count):
        seg = SECONDARY["external"] if rng.random() < 0.6 else SECONDARY["control"]
        body = "".join("01*"[int(rng.integers(3))] for _ in range(payload))
        out.append(Rule([seg + body], actions[int(rng.integers(len(actions)))], f"r{n + 1}", strength))
    return out


class AdaptiveSimulation:
    """A :class:`~mrcps.sim.simulation.Simulation` whose robots learn.

    Args:
        scenario: the scenario (its ``[system]`` policy is replaced by ``bid``).
        rules: per robot, its learning rules; ``None`` takes the scenario's programs.
        seed: the world's seed.
        learn: credit assignment on (``False``: strengths frozen).
        ga: GA settings; ``GAParams(period=0)`` switches the GA and covering off.
        bids: bidding and tax parameters.
        capacity: the list capacity (default: the scenario's).
    """

    def __init__(
        self,
        scenario: Scenario,
        rules: list[list[Rule]] | None = None,
        *,
        seed: int | None = None,
        learn: bool = True,
        ga: GAParams | None = None,
        bids: BidParams | None = None,
        capacity: int | None = None,
    ) -> None:
        overrides: dict[str, Any] = {"policy": "bid"}
        if capacity is not None:
            overrides["capacity"] = capacity
        self.sim = Simulation(scenario, seed=seed, **overrides)
        self.mrc = self.sim.mrc
        self.params = bids or BidParams()
        self.mrc.bid_params = self.params
        self.ga = ga or GAParams()
        self.learn = learn
        self.rng = np.random.default_rng(np.random.SeedSequence(self.sim.seed).spawn(4)[3])
        self.mrc.noise = self.rng if learn else None
        self.rules = rules if rules is not None else [rules_of(s.program) for s in self.mrc.specs]
        self.payload = [s.program.payload for s in self.mrc.specs]
        self._specs: list[list[float]] = [[] for _ in self.rules]
        self._compile(range(len(self.rules)))
        self.to_environment = 0.0
        self.taxed = 0.0
        self.payoff_assigned = 0.0
        self.unassigned = 0.0
        self.floored = 0.0
        self.created = 0.0
        self._serial = 0
        books, control = self.mrc.codebooks, SECONDARY["control"]
        #: per robot (robot ``j`` at ``j - 1``), the control actions its codebook knows, robot-relative
        #: (what covering and random rules draw from)
        self.actions = [
            [control + code[: self.payload[j]] for code, _ in books[j].items() if set(code[self.payload[j] :]) <= {"0"}]
            for j in range(len(self.rules))
        ]
        self._previous: list[int] = []
        self._producers: dict[int, list[Rule]] = {}
        self.sim.observers.append(self._observe)

    def _compile(self, robots: Iterable[int]) -> None:
        """Give these robots (0-based) their rules as their programs, with their strengths (one
        recompilation of the system's set for all of them)."""
        changed = {  # keyed by robot (1…r)
            j + 1: (program_of(self.rules[j], self.mrc.specs[j].program.payload), [r.strength for r in self.rules[j]])
            for j in robots
        }
        if not changed:
            return
        self.mrc.set_programs(changed)  # type: ignore[arg-type]
        for k in changed:
            self._specs[k - 1] = [specificity(p) for p in self.mrc.sets[k - 1]]

    def total_strength(self) -> float:
        """The sum of every rule's strength."""
        return sum(r.strength for rules in self.rules for r in rules)

    def run(self, steps: int) -> Iterator[MRCStepRecord]:
        """Run ``steps`` steps, learning as it goes; yields each step's record."""
        yield from self.sim.run(steps)

    def _observe(self, sim: Simulation, record: StepRecord) -> None:
        """Credit assignment and the GA after step ``record.step``; then the system gets the new strengths."""
        assert isinstance(record, MRCStepRecord)
        if record.step == 0:  # a new run: nothing was posted before its first list
            self._producers = {}
        else:
            sats: list[list[int]] = [[] for _ in self.rules]
            for g in record.satisfied:
                k, i = self.mrc.robot_of(g)
                sats[k - 1].append(i)
            new_list = set(record.values)
            sets = self.mrc.sets
            winners = [[i for i in sat if sets[j][i].action_value in new_list] for j, sat in enumerate(sats)]
            if self.learn:
                self._credit(self._previous, self._producers, sats, winners)
            self._producers = {}
            for j, win in enumerate(winners):
                for i in win:
                    self._producers.setdefault(sets[j][i].action_value, []).append(self.rules[j][i])
                    self.rules[j][i].wins += 1
            if self.learn and self.ga.period and record.step % self.ga.period == 0:
                self._evolve(record)
        self._previous = record.values
        for j, rules in enumerate(self.rules):
            self.mrc.set_strengths(j + 1, [r.strength for r in rules])

    def _credit(
        self,
        state: Sequence[int],
        producers: dict[int, list[Rule]],
        sats: list[list[int]],
        winners: list[list[int]],
    ) -> None:
        params = self.params
        by_mask: dict[int, dict[int, list[int]]] = {}  # the previous list indexed by each condition's mask

        def matching(mask: int, value: int) -> list[int]:
            index = by_mask.get(mask)
            if index is None:
                index = by_mask[mask] = {}
                for m in state:
                    index.setdefault(m & mask, []).append(m)
            return index.get(value, [])

        for j, rules in enumerate(self.rules):
            ps = self.mrc.sets[j]
            for i in winners[j]:
                rule = rules[i]
                b = bid(rule.strength, self._specs[j][i], params)
                rule.strength -= b
                suppliers: list[Any] = []
                for c in ps[i].conditions:
                    if c.negated:
                        continue
                    for m in matching(c.mask, c.value):
                        suppliers.extend(producers.get(m) or [ENV])
                unique = list({id(s): s for s in suppliers}.values()) or [ENV]
                share = b / len(unique)
                for s in unique:
                    if s is ENV:
                        self.to_environment += share
                    else:
                        s.strength += share
            for i in sats[j]:
                tax = params.bid_tax * rules[i].strength
                rules[i].strength -= tax
                self.taxed += tax
            if params.life_tax:
                for r in rules:
                    tax = params.life_tax * r.strength
                    r.strength -= tax
                    self.taxed += tax
            pay = self.sim.last_payoff[j]
            if winners[j]:
                share = pay / len(winners[j])
                for i in winners[j]:
                    rules[i].strength += share
                    rules[i].payoff += share
                self.payoff_assigned += pay
            else:
                self.unassigned += pay
            for r in rules:
                if r.strength < 0:
                    self.floored += -r.strength
                    r.strength = 0.0

    def _evolve(self, record: MRCStepRecord) -> None:
        L = self.mrc.layout
        seen: dict[int, list[tuple[int, str]]] = {}  # each robot's camera messages of this step
        for m in record.external:
            d = L.decode(m)
            if d.robot is not None and d.kind == "external":
                seen.setdefault(d.robot - 1, []).append((int(m, 2), d.payload))
        changed = []
        for j, rules in enumerate(self.rules):
            p = self.payload[j]
            mean = float(np.mean([r.strength for r in rules])) if rules else 10.0
            # covering: an external message of this robot that no production's condition matches
            ps = self.mrc.sets[j]
            grew = False
            for value, payload in seen.get(j, []):
                if any(not c.negated and c.matches(value) for prod in ps for c in prod.conditions):
                    continue
                self._serial += 1
                child = cover(
                    SECONDARY["external"] + payload[:p], self.actions[j], mean, self.ga, self.rng, self._serial
                )
                self._insert(rules, child)
                grew = True
            for child in breed(rules, self.ga, self.rng, self._serial + 1):
                self._serial += 1
                self._insert(rules, child)
                grew = True
            if grew:
                changed.append(j)
        self._compile(changed)

    def _insert(self, rules: list[Rule], child: Rule) -> None:
        taken = {r.label for r in rules}
        base, n = child.label, 1
        while child.label in taken:  # labels stay unique across episodes
            n += 1
            child.label = f"{base}_{n}"
        self.created += child.strength
        if len(rules) < self.ga.max_rules:
            rules.append(child)
            return
        victim = crowding_victim(rules, child, self.ga, self.rng)
        if victim is not None:
            rules[victim] = replace(child)

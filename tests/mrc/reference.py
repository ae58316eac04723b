"""A plain reference of the multi-robot step: every robot's set matched separately, as on a robot
processor of its own, candidates built by a loop, the protected rule and interpretation written out.

Only tests use it: :class:`mrcps.mrc.system.MRCSystem` compiles every robot into one set and matches
once; the property in ``test_one_set.py`` shows that both give the same lists, fired productions
and commands.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mrcps.bidding import BidParams, effective_bid, specificity
from mrcps.bits import to_bits
from mrcps.matching import ReferenceMatcher
from mrcps.mrc.conflicts import resolve
from mrcps.mrc.robot import Nothing, Robot
from mrcps.mrc.system import MRCSystem
from mrcps.production import Condition, ProductionSet
from mrcps.selection import Candidate, Selection, select, select_fair


def robot_candidates(ps: ProductionSet, robot: int, sat: list[int], policy: str) -> list[Candidate]:
    """What one robot posts: per action its best producer (bid, or priority then strength; then file order)."""
    best: dict[int, tuple[tuple[float, ...], Candidate]] = {}
    for i in sat:
        p = ps.productions[i]
        order = robot << 32 | i
        if policy == "bid":
            value = effective_bid(p.strength, specificity(p), BidParams())
            key: tuple[float, ...] = (-value, order)
        else:
            value = p.strength
            key = (-p.priority, -p.strength, order)
        c = Candidate(p.action_value, p.priority, value, order, robot)
        if p.action_value not in best or key < best[p.action_value][0]:
            best[p.action_value] = (key, c)
    return sorted((c for _, c in best.values()), key=lambda c: c.order)


@dataclass
class ReferenceMRC:
    """The same system as an :class:`MRCSystem` built from the same arguments, stepped the plain way."""

    system: MRCSystem  # only its compiled per-robot sets, codebooks, layout and options are read
    protect: list[str] = field(default_factory=list)
    seed: int | None = None

    def __post_init__(self) -> None:
        s = self.system
        self.sets = s.sets
        self.matchers = [ReferenceMatcher(ps) for ps in self.sets]
        self.robots = [
            Robot(j + 1, subroutines=spec.subroutines, epsilon=spec.epsilon) for j, spec in enumerate(s.specs)
        ]
        self.rng = np.random.default_rng(self.seed)
        self.state: list[int] = []
        self.step_index = 0
        self.patterns = [Condition(p) for p in self.protect]

    def reset(self, external: list[int]) -> dict[str, object]:
        self.step_index = 0
        return self._build(external, [[] for _ in self.sets])

    def step(self, external: list[int]) -> dict[str, object]:
        # nothing fires on an empty list (paper §II: the system stops processing)
        sats = [m.satisfied_ints(self.state) if self.state else [] for m in self.matchers]
        self.step_index += 1
        return self._build(external, sats)

    def _build(self, external: list[int], sats: list[list[int]]) -> dict[str, object]:
        s = self.system
        ext = list(dict.fromkeys(external))
        per_robot = [
            robot_candidates(ps, j, sat, s.policy) for j, (ps, sat) in enumerate(zip(self.sets, sats, strict=True))
        ]
        union = set(ext) | {c.message for cs in per_robot for c in cs}
        if s.capacity is None or len(union) <= s.capacity:
            new, dropped = sorted(union), []
        else:
            cands = [c for cs in per_robot for c in cs if c.message not in set(ext)]
            chosen = self._choose(ext, cands, s.capacity)
            new, dropped = sorted(set(chosen.kept)), sorted(chosen.dropped)
        self.state = new
        return {
            "messages": new,
            "dropped": dropped,
            "fired": [[self.sets[j][i].label for i in sat] for j, sat in enumerate(sats)],
            "commands": self._interpret(new, per_robot),
        }

    def _choose(self, ext: list[int], cands: list[Candidate], capacity: int) -> Selection:
        s = self.system
        protected = [m for m in ext if self._protected(m)][:capacity]
        share = s.protect_share if s.protect_share is not None else capacity
        queues: list[list[int]] = [[] for _ in self.sets]
        for c in sorted(cands, key=lambda c: c.order):
            if self._protected(c.message) and len(queues[c.group]) < share:
                queues[c.group].append(c.message)
        turn = self.step_index % len(queues)  # robots' protected messages: round-robin from robot step mod r
        while len(protected) < capacity and any(queues):
            q = queues[turn]
            while q and q[0] in protected:
                q.pop(0)
            if q:
                protected.append(q.pop(0))
            turn = (turn + 1) % len(queues)
        ext = [m for m in ext if m not in protected]
        cands = [c for c in cands if c.message not in protected]
        room = capacity - len(protected)
        if not s.fairness:
            cands = merge(cands, s.policy)  # per message the best of the robots' candidates
        if room == 0:
            return Selection(protected, [*ext, *dict.fromkeys(c.message for c in cands)], False)
        if s.fairness:
            groups = [[c for c in cands if c.group == j] for j in range(len(self.sets))]
            chosen = select_fair(
                ext, groups, room, s.policy, self.rng, external_first=s.external_first, start=self.step_index
            )
        else:
            chosen = select(ext, cands, room, s.policy, self.rng, external_first=s.external_first)
        return Selection([*protected, *chosen.kept], chosen.dropped, chosen.drew_random)

    def _protected(self, m: int) -> bool:
        return any(c.matches(m) for c in self.patterns)

    def _interpret(self, messages: list[int], per_robot: list[list[Candidate]]) -> list[list[str]]:
        s, k = self.system, self.system.layout.payload
        out = []
        best = {c.message: c for c in merge([c for cs in per_robot for c in cs], s.policy)}
        for j, robot in enumerate(self.robots):
            seg = s.layout.segment(j + 1, "control")
            commands, priorities = [], {}
            for m in messages:  # every message, every robot: the obvious way
                if not seg.contains(m):
                    continue
                cmd = s.codebooks[j].command(to_bits(m, s.width)[-k:])
                if cmd is not None:
                    commands.append(cmd)
                    p = best[m].priority if m in best else 0
                    priorities[cmd] = max(priorities.get(cmd, p), p)
            kept, _ = resolve(commands, s.conflicts, priorities)
            for c in kept:
                robot.apply(c, Nothing())
            out.append([str(c) for c in kept])
        return out


def merge(cands: list[Candidate], policy: str) -> list[Candidate]:
    """The robots' candidates merged: per message the best by the policy's key, in order."""
    best: dict[int, Candidate] = {}
    for c in cands:
        if c.message not in best or _key(c, policy) < _key(best[c.message], policy):
            best[c.message] = c
    return sorted(best.values(), key=lambda c: c.order)


def _key(c: Candidate, policy: str) -> tuple[float, ...]:
    return (-c.strength, c.order) if policy == "bid" else (-c.priority, -c.strength, c.order)

"""The genetic algorithm over a robot's productions (paper §V, item 3), seeded throughout.

Parents are chosen by strength (roulette wheel); their condition and action strings (ternary
conditions, binary actions) are crossed over, one-point or uniform, and mutated; offspring
inherit the parents' mean strength and replace weak productions by De Jong crowding (each of
``crowding_factor`` draws of ``crowding_subpop`` productions nominates its weakest; the one
most like the child is replaced). Protected productions (expert ones) and productions with an
absolute reference in any condition or the action (the lock productions) are never replaced.
Covering creates a production for an external message no production matches.

No offspring acts in its robot's external segment (secondary tag ``00``), which only the camera's
image processor writes (paper §3.2): a child whose crossed-over or mutated action would start
with ``00`` keeps its parent's segment bits (and the rest of its action).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mrcps.mrc.tags import SECONDARY, SECONDARY_BITS

__all__ = ["GAParams", "Rule", "breed", "cover", "crowding_victim"]


@dataclass
class Rule:
    """A production that learns: relative condition texts (``~`` for negation), action, strength."""

    conditions: list[str]
    action: str
    label: str
    strength: float = 10.0
    protected: bool = False
    source: str = ""
    payoff: float = 0.0
    wins: int = 0

    @property
    def absolute(self) -> bool:
        """Whether any condition (negated or not) or the action is an absolute reference (``@…``)."""
        return self.action.startswith("@") or any(c.lstrip("~").startswith("@") for c in self.conditions)

    def genome(self) -> str:
        """Conditions then action, without negation marks."""
        return "".join(c.lstrip("~") for c in self.conditions) + self.action


@dataclass(frozen=True)
class GAParams:
    """GA settings (period in steps; 0 switches the GA off)."""

    period: int = 100
    p_crossover: float = 0.8
    p_uniform: float = 0.5
    p_mutation: float = 0.02
    crowding_factor: int = 3
    crowding_subpop: int = 3
    p_hash: float = 0.33
    max_rules: int = 20


def _similarity(a: str, b: str) -> int:
    return sum(x == y for x, y in zip(a, b, strict=False))


def crowding_victim(rules: Sequence[Rule], child: Rule, params: GAParams, rng: np.random.Generator) -> int | None:
    """The index De Jong crowding replaces, or ``None`` when every production is protected."""
    free = [i for i, r in enumerate(rules) if not r.protected and not r.absolute]
    if not free:
        return None
    nominees = []
    for _ in range(max(1, params.crowding_factor)):
        pool = rng.choice(free, size=min(len(free), params.crowding_subpop), replace=False)
        nominees.append(min(pool, key=lambda i: (rules[i].strength, i)))
    g = child.genome()
    return int(max(nominees, key=lambda i: (_similarity(rules[i].genome(), g), -i)))


def _mutate(text: str, alphabet: str, p: float, rng: np.random.Generator) -> str:
    out = []
    for ch in text:
        if rng.random() < p:
            others = [a for a in alphabet if a != ch]
            ch = others[int(rng.integers(len(others)))]
        out.append(ch)
    return "".join(out)


def breed(rules: Sequence[Rule], params: GAParams, rng: np.random.Generator, serial: int) -> list[Rule]:
    """Two offspring of two strength-selected parents with the same shape (``[]`` if none fit)."""
    evolvable = [r for r in rules if not r.absolute]
    weights = np.array([max(r.strength, 0.0) for r in evolvable])
    if len(evolvable) < 2 or weights.sum() <= 0:
        return []
    p = weights / weights.sum()
    a = evolvable[int(rng.choice(len(evolvable), p=p))]
    same = [r for r in evolvable if len(r.conditions) == len(a.conditions) and r is not a]
    if not same:
        return []
    ws = np.array([max(r.strength, 0.0) for r in same]) + 1e-12
    b = same[int(rng.choice(len(same), p=ws / ws.sum()))]
    ga, gb = a.genome(), b.genome()
    if rng.random() < params.p_crossover:
        if rng.random() < params.p_uniform:
            mask = rng.random(len(ga)) < 0.5
            ca = "".join(x if m else y for x, y, m in zip(ga, gb, mask, strict=True))
            cb = "".join(y if m else x for x, y, m in zip(ga, gb, mask, strict=True))
        else:
            cut = int(rng.integers(1, len(ga)))
            ca, cb = ga[:cut] + gb[cut:], gb[:cut] + ga[cut:]
    else:
        ca, cb = ga, gb
    width = len(a.action)
    children = []
    for n, (g, parent) in enumerate(((ca, a), (cb, b))):
        conds, pos = [], 0
        for c in parent.conditions:
            w = len(c.lstrip("~"))
            text = _mutate(g[pos : pos + w], "01*", params.p_mutation, rng)
            conds.append(("~" if c.startswith("~") else "") + text)
            pos += w
        action = _mutate(g[pos : pos + width], "01", params.p_mutation, rng)
        if action[:SECONDARY_BITS] == SECONDARY["external"]:  # only the camera posts there
            action = parent.action[:SECONDARY_BITS] + action[SECONDARY_BITS:]
        children.append(Rule(conds, action, f"ga{serial}_{n}", (a.strength + b.strength) / 2))
    return children


def cover(
    message: str, actions: Sequence[str], strength: float, params: GAParams, rng: np.random.Generator, serial: int
) -> Rule:
    """A production whose condition matches ``message`` (a relative external message), with some
    payload bits generalised to ``*`` and an action drawn from ``actions``."""
    segment, payload = message[:SECONDARY_BITS], message[SECONDARY_BITS:]
    cond = segment + "".join("*" if rng.random() < params.p_hash else ch for ch in payload)
    return Rule([cond], actions[int(rng.integers(len(actions)))], f"cover{serial}", strength)

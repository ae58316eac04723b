"""Why did (or didn't) a production fire? The CLIPS ``(matches)`` and ``(agenda)`` questions (paper §II).

A production fires at step ``t`` when every condition holds on list ``t - 1`` (a positive
condition holds when some message matches its pattern, a negated one when none does); the
satisfied productions post their actions as *candidates* (:func:`mrcps.selection.candidates`:
one per distinct action, carrying its best producer's rank), and when more distinct messages
compete than the list's capacity ``m`` holds, the selection policy keeps ``m``.

:func:`matches` answers, for one production and one list, which condition matched which
message, or which condition found none. :func:`agenda` lays out a step: every satisfied
production (as the compiled matcher of the run found them: the step record's own), the
candidates as the system ranks them (its :meth:`~mrcps.system.ProductionSystem.candidates`, never
a copy of the rule), and which of them lost list space to capacity and why. Nothing here runs a
step: the caller hands in the record of step ``t`` and list ``t - 1``.

Examples:
    >>> from mrcps.rulefile import parse_rules
    >>> ps = parse_rules("go: 01, ~11 / 10\\n")
    >>> m = matches(ps, "go", ["01", "11"], step=3)
    >>> m.satisfied, [c.messages for c in m.conditions]
    (False, [('01',), ('11',)])
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from mrcps.bits import to_bits
from mrcps.candidates import index_of
from mrcps.errors import ConfigError
from mrcps.production import ProductionSet
from mrcps.selection import Candidate
from mrcps.system import ProductionSystem
from mrcps.trace import StepRecord

__all__ = ["Agenda", "AgendaEntry", "ConditionMatch", "Matches", "agenda", "format_agenda", "format_matches", "matches"]


@dataclass(frozen=True)
class ConditionMatch:
    """One condition against a list.

    Attributes:
        condition: its text (``~`` for a negated one).
        messages: the messages on the list that match its pattern, ascending.
        holds: whether the condition holds (negation applied).
    """

    condition: str
    messages: tuple[str, ...]
    holds: bool

    def to_json(self) -> dict[str, Any]:
        """``{"condition", "messages", "holds"}``."""
        return {"condition": self.condition, "messages": list(self.messages), "holds": self.holds}


@dataclass(frozen=True)
class Matches:
    """A production's conditions against the list it was matched with at ``step``."""

    step: int
    label: str
    production: str
    listed: tuple[str, ...]
    conditions: tuple[ConditionMatch, ...]

    @property
    def satisfied(self) -> bool:
        """Whether every condition holds: the production fires at ``step``."""
        return all(c.holds for c in self.conditions)

    def to_json(self) -> dict[str, Any]:
        """The stable ``--json`` object."""
        return {
            "step": self.step,
            "label": self.label,
            "production": self.production,
            "list": list(self.listed),
            "satisfied": self.satisfied,
            "conditions": [c.to_json() for c in self.conditions],
        }


def matches(productions: ProductionSet, label: str, listed: Sequence[str], step: int) -> Matches:
    """Production ``label``'s conditions against ``listed``, the list matched at ``step`` (list ``step - 1``).

    Raises:
        ConfigError: no production has that label.
    """
    try:
        p = productions.by_label(label)
    except KeyError:
        raise ConfigError(f"--production: no production labelled {label!r}") from None
    ordered = sorted(listed)
    out = []
    for c in p.conditions:
        hit = tuple(m for m in ordered if c.matches(m))
        out.append(ConditionMatch(str(c), hit, not hit if c.negated else bool(hit)))
    return Matches(step, label, str(p), tuple(ordered), tuple(out))


def format_matches(m: Matches) -> str:
    """``m`` for a person: one line per condition, then the verdict."""
    lines = [f"step {m.step}: {m.label}: {m.production}", f"  list {m.step - 1}: {' '.join(m.listed) or '(empty)'}"]
    for c in m.conditions:
        if c.condition.startswith("~"):
            what = "holds: no message matches" if c.holds else f"fails: matched by {' '.join(c.messages)}"
        else:
            what = f"matched by {' '.join(c.messages)}" if c.holds else "fails: no message matches"
        lines.append(f"  condition {c.condition}: {what}")
    if not m.listed:
        lines.append("  nothing fires on an empty list")
    verdict = "fires" if m.satisfied and m.listed else "does not fire"
    lines.append(f"  {m.label} {verdict} at step {m.step}")
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class AgendaEntry:
    """A satisfied production and what became of the message it posts.

    Attributes:
        label, production: the production.
        robot: its owner (1-based) in a multi-robot system, else ``None``.
        priority, strength: its rank as the selection policy reads it (strength: the current
            strength, or under ``bid`` the effective bid).
        message: its action.
        producer: the label of the message's best producer (itself, or one that outranks it).
        status: ``kept`` (on the new list), ``external`` (the outside world posted the same
            message), or ``dropped`` (lost to capacity).
        reason: for ``dropped``, why.
    """

    label: str
    production: str
    robot: int | None
    priority: int
    strength: float
    message: str
    producer: str
    status: str
    reason: str = ""

    def to_json(self) -> dict[str, Any]:
        """The stable ``--json`` object."""
        return {
            "label": self.label,
            "production": self.production,
            "robot": self.robot,
            "priority": self.priority,
            "strength": round(self.strength, 6),
            "message": self.message,
            "producer": self.producer,
            "status": self.status,
            "reason": self.reason,
        }


@dataclass(frozen=True)
class Agenda:
    """Step ``step``: the satisfied productions, their candidates, and what capacity did to them."""

    step: int
    policy: str
    capacity: int | None
    external_first: bool
    listed: tuple[str, ...]
    external: tuple[str, ...]
    kept: tuple[str, ...]
    dropped: tuple[str, ...]
    entries: tuple[AgendaEntry, ...] = field(default=())

    @property
    def candidates(self) -> list[AgendaEntry]:
        """The entries that are their message's best producer (one per candidate message)."""
        return [e for e in self.entries if e.producer == e.label]

    def to_json(self) -> dict[str, Any]:
        """The stable ``--json`` object."""
        return {
            "step": self.step,
            "policy": self.policy,
            "capacity": self.capacity,
            "external_first": self.external_first,
            "list": list(self.listed),
            "external": list(self.external),
            "kept": list(self.kept),
            "dropped": list(self.dropped),
            "satisfied": [e.to_json() for e in self.entries],
            "candidates": [e.message for e in self.candidates],
        }


def _production_index(system: ProductionSystem, c: Candidate) -> int:
    """The index in the whole set of candidate ``c``'s best producer (``order`` is ``group << 32 | index``)."""
    local = index_of(c.order)
    offsets = getattr(system, "offsets", None)
    return int(offsets[c.group]) + local if offsets is not None else local


def agenda(system: ProductionSystem, record: StepRecord, listed: Sequence[str]) -> Agenda:
    """The agenda of step ``record.step`` of ``system`` (right after that step ran), matched on ``listed``.

    The satisfied productions are the record's (what the run's compiled matcher found); the
    candidates are ranked by ``system.candidates`` with its current strengths (a learning run's
    bid noise is not replayed).

    Raises:
        ConfigError: ``record`` is step 0 (the initial list: nothing fires).
    """
    if record.step < 1:
        raise ConfigError("step 0 is the initial list, posted by the outside world: nothing fires at it")
    width, ps = system.width, system.productions
    sat = record.satisfied
    by_group = bool(getattr(system, "fairness", False))
    cands = system.candidates(sat, by_group=by_group)
    best = {(c.group if by_group else 0, c.message): c for c in cands}
    owner = getattr(system, "owner", None)
    kept, dropped, external = set(record.messages), set(record.dropped), set(record.external)
    ranked = _ranks(cands, system.policy, by_group)
    weakest = _weakest_kept(cands, kept, external, system.policy, by_group)
    is_protected = getattr(system, "protected", None)
    internal = [v for v, m in zip(record.values, record.messages, strict=True) if m not in external]
    protected = sum(is_protected(internal)) if is_protected is not None else 0  # the robots' protected ones
    entries = []
    for i in sat:
        p = ps[i]
        group = int(owner[i]) if owner is not None and by_group else 0
        c = best[(group, p.action_value)]
        message = to_bits(c.message, width)
        if message in external:
            status, reason = "external", "the outside world posted the same message"
        elif message in kept:
            status, reason = "kept", ""
        else:
            status = "dropped"
            g = c.group if by_group else 0
            reason = _why_dropped(system, c, ranked[g, c.message], weakest.get(g), len(external & (kept | dropped)))
            if protected:
                reason = reason.replace(
                    "; policy", f", {protected} protected message{'s' * (protected != 1)} kept first; policy", 1
                )
        j = int(owner[i]) + 1 if owner is not None else None
        entries.append(
            AgendaEntry(
                p.label,
                str(p),
                j,
                int(p.priority),
                float(system.strengths[i]),
                message,
                ps[_production_index(system, c)].label,
                status,
                reason,
            )
        )
    return Agenda(
        record.step,
        system.policy,
        system.capacity,
        system.external_first,
        tuple(sorted(listed)),
        tuple(record.external),
        tuple(record.messages),
        tuple(record.dropped),
        tuple(entries),
    )


def _key(c: Candidate, policy: str) -> tuple[float, ...]:
    return (-c.strength, c.order) if policy == "bid" else (-c.priority, -c.strength, c.order)


def _ranks(cands: Sequence[Candidate], policy: str, by_group: bool) -> dict[tuple[int, int], tuple[int, int, int]]:
    """(group, message) → (its place, 1 = best, in the deterministic ranking of ``policy``; the number of
    candidates ranked; the group, -1 for all) — among its robot's candidates when space is dealt by robot."""
    out: dict[tuple[int, int], tuple[int, int, int]] = {}
    groups: dict[int, list[Candidate]] = {}
    for c in cands:
        groups.setdefault(c.group if by_group else 0, []).append(c)
    for g, members in groups.items():
        for k, c in enumerate(sorted(members, key=lambda c: _key(c, policy)), 1):
            out[g, c.message] = (k, len(members), g if by_group else -1)
    return out


def _weakest_kept(
    cands: Sequence[Candidate], kept: set[str], external: set[str], policy: str, by_group: bool
) -> dict[int, Candidate]:
    """Per group (0 for all), its kept internal candidate that ranks last."""
    width = max((len(m) for m in kept), default=0)
    out: dict[int, Candidate] = {}
    for c in cands:
        bits = to_bits(c.message, width) if width else ""
        if bits in kept and bits not in external:
            g = c.group if by_group else 0
            if g not in out or _key(c, policy) > _key(out[g], policy):
                out[g] = c
    return out


def _why_dropped(
    system: ProductionSystem, c: Candidate, place: tuple[int, int, int], weakest: Candidate | None, externals: int
) -> str:
    m, policy = system.capacity, system.policy
    head = f"list full: capacity {m}"
    if system.external_first and externals:
        head += f", the outside world's {externals} message{'s' * (externals != 1)} go first"
        if m is not None and externals >= m:
            return head + ": no place left for the productions' messages"
    k, n, group = place
    among = (
        f"of robot {group + 1}'s {n} candidates (places are dealt round-robin by robot)"
        if group >= 0
        else f"of {n} candidates"
    )
    rank = f"ranked {k} {among}"
    if policy == "priority":
        than = (
            ""
            if weakest is None
            else f"; the weakest kept: (priority {weakest.priority}, strength {weakest.strength:g})"
        )
        return f"{head}; policy priority: (priority {c.priority}, strength {c.strength:g}, file order) {rank}{than}"
    if policy == "bid":
        than = "" if weakest is None else f"; the lowest kept bid is {weakest.strength:.4g}"
        return f"{head}; policy bid: effective bid {c.strength:.4g} {rank}{than}"
    if policy == "strength":
        return f"{head}; policy strength: lost the seeded draw weighted by strength (its strength {c.strength:g})"
    return f"{head}; policy random: lost the seeded uniform draw"


def format_agenda(a: Agenda) -> str:
    """``a`` for a person: the list matched, then one line per satisfied production."""
    cap = "no capacity limit" if a.capacity is None else f"capacity {a.capacity}"
    lines = [
        f"step {a.step}: policy {a.policy}, {cap}, external messages {'first' if a.external_first else 'compete'}",
        f"  list {a.step - 1}: {' '.join(a.listed) or '(empty)'}",
        f"  external: {' '.join(a.external) or '(none)'}",
    ]
    if not a.entries:
        lines.append("  no production is satisfied")
    for e in a.entries:
        who = f"robot {e.robot} " if e.robot is not None else ""
        text = f"  {who}{e.label} (priority {e.priority}, strength {e.strength:g}) posts {e.message}: {e.status}"
        if e.producer != e.label:
            text += f" (best producer {e.producer})"
        if e.reason:
            text += f": {e.reason}"
        lines.append(text)
    lines.append(f"  new list {a.step}: {' '.join(a.kept) or '(empty)'}")
    if a.dropped:
        lines.append(f"  dropped: {' '.join(a.dropped)}")
    return "\n".join(lines) + "\n"

"""Static checks of a production set (``mrcps check``).

* duplicate productions (same conditions, as a set, and same action);
* productions that can never fire: some positive condition matches none of the
  messages that can ever be on the list, the set's actions plus the declared
  external patterns;
* whether every one-message list ``{x}`` satisfies some production, so that the list
  can never empty by itself (paper §II, covers: a cover is of strings). Every production
  counts, negated conditions included: ``{x}`` satisfies ``p`` when ``x`` matches all of
  ``p``'s positive conditions and none of its negated ones
  (:func:`~mrcps.analysis.cover.single_message_cover`). Without negated conditions this is
  every non-empty list (a list containing ``x`` satisfies what ``{x}`` does); with them, a
  longer list can still satisfy nothing. A witness is a message on which, alone on the list,
  nothing fires.

Cost: parsing and duplicates are ``O(P log P)`` for ``P`` productions; dead productions are
near-linear in ``P`` for any number of care masks (:func:`blocking_conditions`: a mask shared by
many conditions projects the ``A`` actions once, any other condition leapfrogs over the sorted
actions in a few dozen jumps, and falls back to the projection when the jumps cost more); the
cover is a SAT problem (co-NP-complete), bounded by ``cover_timeout`` seconds and reported
``undecided`` when it runs out.

These checks know nothing of robots; the check for contradictory robot control commands is
:mod:`mrcps.mrc.check`, built on :func:`possible_messages` and :func:`blocking_condition`.

Every result is a :class:`~mrcps.analysis.findings.Finding` of a registered kind
(:mod:`mrcps.analysis.findings`, which holds the kinds these checks report and the
:class:`~mrcps.analysis.findings.CheckReport`; re-exported here).

Examples:
    >>> from mrcps.rulefile import parse_rules
    >>> ps = parse_rules("external 0*\\na: 0* / 10\\nb: 0* / 10\\nc: 11 / 01\\n")
    >>> for f in check_productions(ps).findings:
    ...     print(f)
    a, b: warning[duplicate-productions]: a, b have the same conditions and action (all but one are redundant)
    c: warning[never-fires]: c never fires: condition 11 matches no action and no external message
    note[not-covered]: no production fires on the list [10]; it empties there unless the outside world posts (§II)
"""

from __future__ import annotations

import bisect
from collections.abc import Iterable

import numpy as np
from numpy.typing import NDArray

from mrcps.analysis.cover import intersect, single_message_cover
from mrcps.analysis.findings import (
    KINDS,
    CheckReport,
    Finding,
    FindingKind,
    Severity,
    fails,
    finding_kind,
)
from mrcps.bits import mask_value
from mrcps.production import Condition, Production, ProductionSet

__all__ = [
    "KINDS",
    "CheckReport",
    "Finding",
    "FindingKind",
    "Severity",
    "blocking_condition",
    "blocking_conditions",
    "check_productions",
    "fails",
    "finding_kind",
    "intersect",
    "possible_messages",
]


def _compatible(cond: Condition, pattern: tuple[int, int]) -> bool:
    mask, value = pattern
    return ((cond.mask & mask) & (cond.value ^ value)) == 0


def possible_messages(ps: ProductionSet, externals: Iterable[str]) -> list[tuple[int, int]]:
    """(mask, value) of every pattern a message on the list can have: the set's actions and ``externals``."""
    return [mask_value(a) for a in {p.action for p in ps}] + [mask_value(e) for e in externals]


def blocking_condition(p: Production, possible: list[tuple[int, int]]) -> Condition | None:
    """A positive condition of ``p`` that matches none of the ``possible`` patterns, if any: ``p`` never fires.

    One production against every pattern; :func:`blocking_conditions` does a whole set at once.
    """
    for c in p.conditions:
        if not c.negated and not any(_compatible(c, e) for e in possible):
            return c
    return None


def blocking_conditions(ps: ProductionSet, externals: Iterable[str]) -> list[Condition | None]:
    """:func:`blocking_condition` for every production of ``ps``, near-linear in ``P``.

    Each positive condition ``(mask, value)`` asks whether some action ``a`` has
    ``a & mask == value`` (or some external pattern is compatible). The distinct actions are
    sorted once; a condition then *leapfrogs* over them (:func:`_next_match`): look at the first
    action at or above the smallest value it matches; if that action mismatches, jump to the
    smallest matching value above it, and again. Each jump skips whole sub-cubes, so a
    condition settles in a few dozen jumps on diverse masks. A care mask shared by many
    conditions, or conditions still open once the jumps have cost as much as sorting, use one
    sorted projection of the actions per mask instead (``O(A log A)`` per mask, the old way).
    The ``E`` external patterns are each one pass over the ``C`` conditions.
    """
    ext = [mask_value(e) for e in externals]
    if ps.width <= 64:
        return _blocking_numpy(ps, ext)
    actions = sorted({p.action_value for p in ps})
    projected: dict[int, set[int]] = {}
    reachable: dict[tuple[int, int], bool] = {}
    full = (1 << ps.width) - 1

    def live(c: Condition) -> bool:
        key = (c.mask, c.value)
        known = reachable.get(key)
        if known is None:
            known = any(((c.mask & m) & (c.value ^ v)) == 0 for m, v in ext)
            if not known:
                seen = projected.get(c.mask)
                found = None if seen is not None else _leapfrog_python(actions, c.mask, c.value, full)
                if found is None:  # the jumps cost as much as a projection: project this mask once
                    if seen is None:
                        mask = c.mask
                        seen = projected[mask] = {a & mask for a in actions}
                    found = c.value in seen
                known = found
            reachable[key] = known
        return known

    return [next((c for c in p.conditions if not c.negated and not live(c)), None) for p in ps]


def _leapfrog_python(actions: list[int], mask: int, value: int, full: int) -> bool | None:
    """Whether some of the sorted ``actions`` matches ``(mask, value)``; ``None`` past ``len(actions) // 2`` jumps."""
    free = ~mask & full
    y = value
    for _ in range(len(actions) // 2 + 1):
        i = bisect.bisect_left(actions, y)
        if i == len(actions):
            return False
        a = actions[i]
        diff = (a ^ value) & mask
        if diff == 0:
            return True
        low = (1 << diff.bit_length()) - 1  # the bits at and below the highest mismatch
        if a & (low + 1) >> 1:  # a has 1 there, the condition 0: raise the free bits above it
            up = (((a & free & ~low) | ~free | low) + 1) & free & ~low
            if up == 0:
                return False
            y = value | up
        else:  # a has 0 there, the condition 1: keep a above it, the condition's least below
            y = (a & ~low) | (value & low)
    return None


_U1 = np.uint64(1)


def _highest_bit(x: NDArray[np.uint64]) -> NDArray[np.uint64]:
    """The highest set bit of each element (0 for 0)."""
    for s in (1, 2, 4, 8, 16, 32):
        x = x | (x >> np.uint64(s))
    return x ^ (x >> _U1)


def _next_match(
    a: NDArray[np.uint64], mask: NDArray[np.uint64], value: NDArray[np.uint64], free: NDArray[np.uint64]
) -> tuple[NDArray[np.uint64], NDArray[np.bool_]]:
    """The smallest value above each ``a`` (which mismatches) that matches ``(mask, value)``, and where there is none.

    ``free`` is ``~mask`` within the width. At the highest care bit where ``a`` mismatches: if
    the condition wants 1 there, keep ``a`` above it and take the condition's least value from
    it down; if it wants 0, the free bits above it must count up by one (none left: no match).
    """
    h = _highest_bit((a ^ value) & mask)
    low = h | (h - _U1)  # bits at and below the mismatch
    raise_free = (a & h) != 0
    up = (((a & free & ~low) | ~free | low) + _U1) & free & ~low
    return np.where(raise_free, value | up, (a & ~low) | (value & low)), raise_free & (up == 0)


def _leapfrog(
    acts: NDArray[np.uint64],
    masks: NDArray[np.uint64],
    values: NDArray[np.uint64],
    width: int,
    live: NDArray[np.bool_],
    todo: NDArray[np.intp],
    switch: float,
) -> NDArray[np.intp]:
    """Mark ``live`` the conditions ``todo`` some of the sorted ``acts`` matches; return those still open.

    All of ``todo`` jump at once, one :func:`_next_match` per round. Every 8 rounds the jumps
    spent so far are set against projecting the open conditions' distinct masks (``switch``
    jumps per action per mask); once they cost more, the open ones are returned for
    :func:`_project` (so the total is within about twice the cheaper of the two).
    """
    full = np.uint64((1 << width) - 1)
    r, m, v = todo, masks[todo], values[todo]
    free, y = ~m & full, v.copy()
    spent, rounds = 0.0, 0
    while r.size:
        i = np.searchsorted(acts, y)
        inside = i < len(acts)
        r, m, v, free, i = r[inside], m[inside], v[inside], free[inside], i[inside]
        a = acts[i]
        hit = ((a ^ v) & m) == 0
        live[r[hit]] = True
        miss = ~hit
        r, m, v, free, a = r[miss], m[miss], v[miss], free[miss], a[miss]
        y, none = _next_match(a, m, v, free)
        more = ~none
        r, m, v, free, y = r[more], m[more], v[more], free[more], y[more]
        spent += r.size + 64  # a round's fixed cost, in jumps
        rounds += 1
        if rounds % 8 == 0 and spent >= switch * len(acts) * len(np.unique(m)):
            break
    return r


def _project(
    acts: NDArray[np.uint64],
    masks: NDArray[np.uint64],
    values: NDArray[np.uint64],
    live: NDArray[np.bool_],
    todo: NDArray[np.intp],
) -> None:
    """Mark ``live`` the conditions ``todo`` that some action matches: one sorted projection of ``acts`` per mask."""
    order = todo[np.argsort(masks[todo], kind="stable")]
    bounds = np.flatnonzero(np.diff(masks[order])) + 1
    for group in np.split(order, bounds) if len(order) else []:
        projected = np.sort(acts & masks[group[0]])  # sorting, not hashing: numpy's unique is slow here
        wanted = values[group]
        at = np.minimum(np.searchsorted(projected, wanted), len(projected) - 1)
        live[group] |= projected[at] == wanted


def _blocking_numpy(
    ps: ProductionSet, ext: list[tuple[int, int]], *, shared: float = 1 / 32, switch: float = 0.5
) -> list[Condition | None]:
    """:func:`blocking_conditions` for widths up to 64.

    A mask held by at least ``shared`` · ``A`` open conditions goes straight to :func:`_project`,
    the others to :func:`_leapfrog` (``switch``: its budget); tests vary both to drive every path.
    """
    acts = np.array([p.action_value for p in ps], dtype=np.uint64)
    positive = [(i, c) for i, p in enumerate(ps) for c in p.conditions if not c.negated]
    masks = np.array([c.mask for _, c in positive], dtype=np.uint64)
    values = np.array([c.value for _, c in positive], dtype=np.uint64)
    live = np.zeros(len(positive), dtype=bool)
    for m, v in ext:  # the few external patterns, each against every condition at once
        live |= ((masks & np.uint64(m)) & (values ^ np.uint64(v))) == 0
    todo = np.flatnonzero(~live)
    if todo.size and acts.size:
        order = todo[np.argsort(masks[todo], kind="stable")]
        group = np.cumsum(np.r_[True, masks[order][1:] != masks[order][:-1]]) - 1
        crowded = np.bincount(group)[group] >= shared * len(acts)
        _project(acts, masks, values, live, order[crowded])
        if not crowded.all():
            rest = _leapfrog(np.unique(acts), masks, values, ps.width, live, order[~crowded], switch)
            _project(acts, masks, values, live, rest)
    out: list[Condition | None] = [None] * len(ps)
    for (i, c), ok in zip(positive, live.tolist(), strict=True):
        if not ok and out[i] is None:
            out[i] = c
    return out


def check_productions(
    ps: ProductionSet, externals: Iterable[str] | None = None, *, cover_timeout: float | None = None
) -> CheckReport:
    """Run the static checks on ``ps``.

    Args:
        ps: the production set.
        externals: patterns of possible external messages; defaults to the set's ``external`` headers.
        cover_timeout: seconds the cover check may take (``None``: no bound); when it runs out
            the cover is ``undecided``.
    """
    ext = tuple(externals) if externals is not None else ps.externals
    groups: dict[tuple[frozenset[tuple[str, bool]], str], list[str]] = {}
    for p in ps:  # same conditions as a set, same action
        groups.setdefault((frozenset((c.pattern, c.negated) for c in p.conditions), p.action), []).append(p.label)
    duplicates = [labels for labels in groups.values() if len(labels) > 1]
    blocked = blocking_conditions(ps, ext)
    never = [(p.label, str(c)) for p, c in zip(ps, blocked, strict=True) if c is not None]
    cover = single_message_cover((p.conditions for p in ps), ps.width, timeout=cover_timeout)
    return CheckReport(duplicates, never, cover, ext, blocked)

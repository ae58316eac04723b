"""Matching productions against a message list (paper §II, step 2).

Three matchers agree on which productions a list satisfies:

:class:`ReferenceMatcher`
    the obvious one: every condition of every production against every message.
:class:`HashMatcher`
    conditions are grouped by care mask; each message is masked once per group
    and looked up in a hash table of the group's condition values. Cost grows with
    masks × messages, not productions × messages. Plain Python ints, so it is the
    fastest for small sets and works at any width.
:class:`~mrcps.array_matcher.ArrayMatcher` (in :mod:`mrcps.array_matcher`, re-exported here)
    the same idea vectorised over ``uint64`` rows (any width, ``ceil(n/64)`` words):
    one open-addressing table keyed by (mask group, masked value), probed for all
    messages at once with numpy, or by a compiled loop when numba is installed
    (the ``fast`` extra). With numba it also builds the next list (:meth:`~mrcps.array_matcher.ArrayMatcher.union`)
    and remembers how: a list it built is matched as its external rows plus actions whose
    matched conditions were found once, when the set was compiled.

All return the indices of the satisfied productions in file order.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from mrcps.errors import ConfigError
from mrcps.production import ProductionSet

__all__ = ["MEMO_BYTES", "ArrayMatcher", "CompiledSet", "HashMatcher", "Matcher", "ReferenceMatcher", "make_matcher"]


class Matcher(Protocol):
    """Anything that finds the productions a list of integer messages satisfies."""

    def satisfied_ints(self, messages: Sequence[int]) -> list[int]:
        """Indices (ascending) of the productions satisfied by ``messages``."""
        ...


@dataclass(frozen=True)
class CompiledSet:
    """A production set flattened for matching: distinct conditions grouped by mask.

    Attributes:
        width: message width.
        masks: distinct care masks, one per group.
        cond_group: group of each distinct condition.
        cond_value: masked value of each distinct condition.
        prod_pos / prod_neg: per production, the distinct positive / negated condition ids.
        actions: distinct action values; ``prod_action[p]`` indexes them.
    """

    width: int
    masks: tuple[int, ...]
    cond_group: tuple[int, ...]
    cond_value: tuple[int, ...]
    prod_pos: tuple[tuple[int, ...], ...]
    prod_neg: tuple[tuple[int, ...], ...]
    actions: tuple[int, ...]
    prod_action: tuple[int, ...]

    @classmethod
    def build(cls, ps: ProductionSet) -> CompiledSet:
        """Flatten ``ps``."""
        group_of: dict[int, int] = {}
        cond_of: dict[tuple[int, int], int] = {}
        action_of: dict[int, int] = {}
        pos_all, neg_all, prod_action = [], [], []
        for p in ps:
            pos: list[int] = []
            neg: list[int] = []
            for c in p.conditions:
                g = group_of.setdefault(c.mask, len(group_of))
                cid = cond_of.setdefault((g, c.value), len(cond_of))
                target = neg if c.negated else pos
                if cid not in target:
                    target.append(cid)
            pos_all.append(tuple(pos))
            neg_all.append(tuple(neg))
            prod_action.append(action_of.setdefault(p.action_value, len(action_of)))
        return cls(
            ps.width,
            tuple(group_of),
            tuple(g for g, _ in cond_of),
            tuple(v for _, v in cond_of),
            tuple(pos_all),
            tuple(neg_all),
            tuple(action_of),
            tuple(prod_action),
        )


class ReferenceMatcher:
    """Every condition of every production against every message: slow and obviously right."""

    def __init__(self, ps: ProductionSet) -> None:
        self._conds = [[(c.mask, c.value, c.negated) for c in p.conditions] for p in ps]

    def satisfied_ints(self, messages: Sequence[int]) -> list[int]:
        """Indices (ascending) of the productions satisfied by ``messages``."""
        out = []
        for i, conds in enumerate(self._conds):
            if all(any(m & mask == value for m in messages) != negated for mask, value, negated in conds):
                out.append(i)
        return out


class HashMatcher:
    """Conditions grouped by care mask, masked messages looked up in per-group dicts."""

    def __init__(self, compiled: CompiledSet) -> None:
        tables: list[dict[int, list[int]]] = [{} for _ in compiled.masks]
        for cid, (g, v) in enumerate(zip(compiled.cond_group, compiled.cond_value, strict=True)):
            tables[g].setdefault(v, []).append(cid)
        self._groups = list(zip(compiled.masks, tables, strict=True))
        self._prods = list(enumerate(zip(compiled.prod_pos, compiled.prod_neg, strict=True)))

    def matched_conditions(self, messages: Sequence[int]) -> set[int]:
        """Ids of the distinct conditions whose pattern some message matches."""
        matched: set[int] = set()
        for mask, table in self._groups:
            for v in {m & mask for m in messages}.intersection(table):
                matched.update(table[v])
        return matched

    def satisfied_ints(self, messages: Sequence[int]) -> list[int]:
        """Indices (ascending) of the productions satisfied by ``messages``."""
        matched = self.matched_conditions(messages)
        return [
            i for i, (pos, neg) in self._prods if all(c in matched for c in pos) and not any(c in matched for c in neg)
        ]


def make_matcher(ps: ProductionSet, kind: str = "hash") -> Matcher:
    """Build a matcher by name: ``reference``, ``hash``, ``numpy`` or ``numba``."""
    if kind == "reference":
        return ReferenceMatcher(ps)
    compiled = CompiledSet.build(ps)
    if kind == "hash":
        return HashMatcher(compiled)
    if kind in ("numpy", "numba"):
        return ArrayMatcher(compiled, use_numba=kind == "numba")
    raise ConfigError(f"unknown matcher {kind!r}: expected reference, hash, numpy or numba")


# the vectorised matcher lives in array_matcher (which compiles this module's CompiledSet): re-exported
from mrcps.array_matcher import MEMO_BYTES, ArrayMatcher  # noqa: E402

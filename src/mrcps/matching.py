"""Matching productions against a message list (paper §II, step 2).

Three matchers agree on which productions a list satisfies:

:class:`ReferenceMatcher`
    the obvious one: every condition of every production against every message.
:class:`HashMatcher`
    conditions are grouped by care mask; each message is masked once per group
    and looked up in a hash table of the group's condition values. Cost grows with
    masks × messages, not productions × messages. Plain Python ints, so it is the
    fastest for small sets and works at any width.
:class:`ArrayMatcher`
    the same idea vectorised over ``uint64`` rows (any width, ``ceil(n/64)`` words):
    one open-addressing table keyed by (mask group, masked value), probed for all
    messages at once with numpy, or by a compiled loop when numba is installed
    (the ``fast`` extra).

All return the indices of the satisfied productions in file order.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from mrcps.message_list import Rows, ints_to_rows, words_for
from mrcps.production import ProductionSet

__all__ = ["ArrayMatcher", "CompiledSet", "HashMatcher", "Matcher", "ReferenceMatcher", "make_matcher"]

_M64 = (1 << 64) - 1
_K1 = 0x9E3779B97F4A7C15
_K2 = 0xFF51AFD7ED558CCD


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
        for cid, (g, v) in enumerate(zip(compiled.cond_group, compiled.cond_value)):
            tables[g].setdefault(v, []).append(cid)
        self._groups = list(zip(compiled.masks, tables))
        self._prods = list(enumerate(zip(compiled.prod_pos, compiled.prod_neg)))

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
            i
            for i, (pos, neg) in self._prods
            if all(c in matched for c in pos) and not any(c in matched for c in neg)
        ]


def _split(value: int, words: int) -> list[int]:
    return [(value >> (64 * (words - 1 - j))) & _M64 for j in range(words)]


def _hash_py(group: int, words: Sequence[int]) -> int:
    h = ((group + 1) * _K1) & _M64
    for w in words:
        h = ((h ^ w) * _K2) & _M64
        h ^= h >> 29
    return h


class ArrayMatcher:
    """Vectorised matching over ``uint64`` rows with one open-addressing hash table.

    Args:
        compiled: the flattened production set.
        use_numba: run the compiled loop (requires numba); ``None`` uses it when installed.
    """

    def __init__(self, compiled: CompiledSet, *, use_numba: bool | None = None) -> None:
        self.width = compiled.width
        self.words = w = words_for(compiled.width)
        n_cond = len(compiled.cond_value)
        bits = max(4, int(np.ceil(np.log2(max(1, 2 * n_cond)))))
        self._size = size = 1 << bits
        self._shift = 64 - bits
        table = np.full(size, -1, dtype=np.int32)
        max_probe = 0
        for cid, (g, v) in enumerate(zip(compiled.cond_group, compiled.cond_value)):
            slot = _hash_py(g, _split(v, w)) >> self._shift
            probe = 0
            while table[(slot + probe) & (size - 1)] >= 0:
                probe += 1
            table[(slot + probe) & (size - 1)] = cid
            max_probe = max(max_probe, probe)
        self._table = table
        self._max_probe = max_probe
        self._gmask = ints_to_rows(list(compiled.masks), compiled.width)
        self._cond_group = np.array(compiled.cond_group, dtype=np.int32)
        self._cond_value = ints_to_rows(list(compiled.cond_value), compiled.width)
        flat, neg, ptr = [], [], [0]
        for pos_ids, neg_ids in zip(compiled.prod_pos, compiled.prod_neg):
            flat += [*pos_ids, *neg_ids]
            neg += [False] * len(pos_ids) + [True] * len(neg_ids)
            ptr.append(len(flat))
        self._prod_cond = np.array(flat, dtype=np.int32)
        self._prod_neg = np.array(neg, dtype=np.bool_)
        self._prod_ptr = np.array(ptr, dtype=np.int64)
        self._n_cond = n_cond
        kernels = _load_kernels() if use_numba in (None, True) else None
        if use_numba and kernels is None:
            from mrcps.errors import ConfigError

            raise ConfigError("the numba matcher needs the 'fast' extra: pip install 'mrcps[fast]'")
        self._kernels = kernels

    @property
    def compiled_loop(self) -> bool:
        """Whether the numba kernel runs the match."""
        return self._kernels is not None

    def satisfied_mask(self, rows: Rows) -> npt.NDArray[np.bool_]:
        """Boolean per production: satisfied by the messages in ``rows`` (shape ``(N, W)``)."""
        if self._kernels is not None:
            result: npt.NDArray[np.bool_] = self._kernels.match(
                rows, self._gmask, self._table, self._shift, self._cond_group, self._cond_value,
                self._prod_ptr, self._prod_cond, self._prod_neg,
            )
            return result
        matched = self._matched_numpy(rows)
        ok = matched[self._prod_cond] != self._prod_neg
        if not len(ok):
            return np.zeros(len(self._prod_ptr) - 1, dtype=np.bool_)
        return np.logical_and.reduceat(ok, self._prod_ptr[:-1])

    def _matched_numpy(self, rows: Rows) -> npt.NDArray[np.bool_]:
        matched = np.zeros(self._n_cond, dtype=np.bool_)
        if not len(rows) or not self._n_cond:
            return matched
        masked = rows[None, :, :] & self._gmask[:, None, :]  # (G, N, W)
        groups = np.arange(len(self._gmask), dtype=np.uint64)[:, None]
        h = (groups + np.uint64(1)) * np.uint64(_K1)
        for j in range(self.words):
            h = (h ^ masked[:, :, j]) * np.uint64(_K2)
            h ^= h >> np.uint64(29)
        slot = (h >> np.uint64(self._shift)).astype(np.int64)
        gidx = np.broadcast_to(groups.astype(np.int32), slot.shape)
        for probe in range(self._max_probe + 1):
            cid = self._table[(slot + probe) & (self._size - 1)]
            hit = cid >= 0
            safe = np.where(hit, cid, 0)
            hit &= self._cond_group[safe] == gidx
            hit &= (self._cond_value[safe] == masked).all(axis=-1)
            matched[safe[hit]] = True
        return matched

    def satisfied_ints(self, messages: Sequence[int]) -> list[int]:
        """Indices (ascending) of the productions satisfied by ``messages``."""
        rows = ints_to_rows(list(messages), self.width)
        return [int(i) for i in np.flatnonzero(self.satisfied_mask(rows))]


def _load_kernels():  # type: ignore[no-untyped-def]
    try:
        from mrcps import _kernels
    except ImportError:
        return None
    return _kernels


def make_matcher(ps: ProductionSet, kind: str = "hash") -> Matcher:
    """Build a matcher by name: ``reference``, ``hash``, ``numpy`` or ``numba``."""
    from mrcps.errors import ConfigError

    if kind == "reference":
        return ReferenceMatcher(ps)
    compiled = CompiledSet.build(ps)
    if kind == "hash":
        return HashMatcher(compiled)
    if kind in ("numpy", "numba"):
        return ArrayMatcher(compiled, use_numba=kind == "numba")
    raise ConfigError(f"unknown matcher {kind!r}: expected reference, hash, numpy or numba")

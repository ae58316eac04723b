"""The engine's two list backends (internal to :mod:`mrcps.system`).

A backend holds the message list in the form its matcher reads and makes the next list from the
satisfied productions' actions:

* :class:`IntBackend`: lists as sorted tuples of ints, matched by :class:`~mrcps.matching.HashMatcher`
  or the reference matcher (small production sets);
* :class:`ArrayBackend`: lists as sorted unique ``uint64`` rows (most significant word first),
  matched by :class:`~mrcps.array_matcher.ArrayMatcher` (large sets, vectorised or compiled).

Both offer the same methods; :func:`make_backend` picks one for a matcher name.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from mrcps.array_matcher import MEMO_BYTES, ArrayMatcher
from mrcps.errors import ConfigError
from mrcps.matching import CompiledSet, HashMatcher, ReferenceMatcher
from mrcps.message_list import Rows, encode_messages, ints_to_rows, rows_to_ints, words_for
from mrcps.production import ProductionSet
from mrcps.world import Posting

__all__ = ["AUTO_ARRAY_THRESHOLD", "MATCHERS", "ArrayBackend", "IntBackend", "as_ints", "make_backend"]

MATCHERS = ("auto", "reference", "hash", "numpy", "numba")

#: Above this many productions ``auto`` picks the vectorised matcher.
AUTO_ARRAY_THRESHOLD = 256


class IntBackend:
    """Lists as sorted tuples of ints; matching by :class:`HashMatcher` or the reference."""

    def __init__(self, compiled: CompiledSet, matcher: HashMatcher | ReferenceMatcher) -> None:
        self.matcher = matcher
        self.actions = [compiled.actions[a] for a in compiled.prod_action]

    def encode(self, posting: Posting, width: int) -> list[int]:
        if isinstance(posting, np.ndarray) and posting.dtype == np.uint64 and posting.shape[1:] == (1,) and width < 64:
            values: list[int] = posting[:, 0].tolist()  # one word: the ints directly (a feed's encoded rows)
            if not values or max(values) >> width == 0:
                return values
        return encode_messages(posting, width)  # checks, and raises with the reason

    def from_ints(self, values: Iterable[int]) -> tuple[int, ...]:
        return tuple(sorted(set(values)))

    def to_ints(self, state: tuple[int, ...]) -> Sequence[int]:
        return state

    def satisfied(self, state: tuple[int, ...]) -> list[int]:
        return self.matcher.satisfied_ints(state)

    def nothing(self) -> list[int]:
        return []

    def sat_indices(self, sat: list[int]) -> list[int]:
        return sat

    def key(self, state: tuple[int, ...]) -> tuple[int, ...]:
        return state

    def union_values(self, ext: list[int], values: np.ndarray, capacity: int | None) -> tuple[int, ...] | None:
        new = {*ext, *values.tolist()}
        if capacity is not None and len(new) > capacity:
            return None
        return tuple(sorted(new))

    def fast_union(self, sat: list[int], ext: list[int], capacity: int | None) -> tuple[int, ...] | None:
        new = set(ext)
        actions = self.actions
        new.update([actions[i] for i in sat])
        if capacity is not None and len(new) > capacity:
            return None
        return tuple(sorted(new))


class ArrayBackend:
    """Lists as sorted unique ``uint64`` rows; matching by :class:`~mrcps.array_matcher.ArrayMatcher`."""

    def __init__(self, compiled: CompiledSet, matcher: ArrayMatcher) -> None:
        self.matcher = matcher
        self.width = compiled.width
        self.words = words_for(compiled.width)
        self.prod_action = np.array(compiled.prod_action, dtype=np.int64)
        self.action_rows = ints_to_rows(list(compiled.actions), compiled.width)

    def encode(self, posting: Posting, width: int) -> Rows | list[int]:
        if isinstance(posting, np.ndarray):
            top = width - 64 * (self.words - 1)  # bits used in the first word
            if (
                posting.dtype != np.uint64
                or posting.ndim != 2
                or posting.shape[1] != self.words
                or (top < 64 and len(posting) and int(posting[:, 0].max()) >> top)
            ):
                encode_messages(posting, width)  # raises with the reason
            return posting
        if self.words == 1 and isinstance(posting, list) and posting and all(type(m) is int for m in posting):
            # a list of plain ints (the simulation's camera messages): checked and converted at once
            if min(posting) < 0 or max(posting) >> width:
                encode_messages(posting, width)  # raises with the reason
            return np.array(posting, dtype=np.uint64).reshape(-1, 1)
        return encode_messages(posting, width)

    def _rows(self, values: Rows | Sequence[int]) -> Rows:
        return values if isinstance(values, np.ndarray) else ints_to_rows(list(values), self.width)

    def from_ints(self, values: Rows | Iterable[int]) -> Rows:
        return unique_rows(self._rows(values if isinstance(values, np.ndarray) else list(values)))

    def to_ints(self, state: Rows) -> Sequence[int]:
        return rows_to_ints(state)

    def satisfied(self, state: Rows) -> np.ndarray:
        return self.matcher.satisfied_mask(state)

    def nothing(self) -> np.ndarray:
        return np.zeros(len(self.prod_action), dtype=np.bool_)

    def sat_indices(self, sat: np.ndarray) -> list[int]:
        return [int(i) for i in np.flatnonzero(sat)]

    def fast_union(self, sat: np.ndarray, ext: Rows | list[int], capacity: int | None) -> Rows | None:
        ext_rows = self._rows(ext)
        if self.matcher.compiled_loop:  # the matcher builds the list, and next step matches it from memory
            new: Rows = self.matcher.union(ext_rows, sat)
        else:
            hit = np.zeros(len(self.action_rows), dtype=np.bool_)
            hit[self.prod_action[sat]] = True
            new = unique_rows(np.concatenate([ext_rows, self.action_rows[hit]]))
        if capacity is not None and len(new) > capacity:
            return None
        return new

    def union_values(self, ext: Rows | list[int], values: np.ndarray, capacity: int | None) -> Rows | None:
        """``ext`` and one-word message ``values`` as a list, or ``None`` over ``capacity``."""
        new = np.unique(np.concatenate([self._rows(ext)[:, 0], values.astype(np.uint64, copy=False)])).reshape(-1, 1)
        if capacity is not None and len(new) > capacity:
            return None
        return new

    def key(self, state: Rows) -> bytes:
        return unique_rows(state).tobytes()


def unique_rows(rows: Rows) -> Rows:
    """``rows`` sorted, each row once."""
    if rows.shape[1] == 1:
        return np.unique(rows[:, 0]).reshape(-1, 1)
    if not len(rows):
        return rows
    order = np.lexsort(rows.T[::-1])
    rows = rows[order]
    keep = np.ones(len(rows), dtype=np.bool_)
    keep[1:] = (rows[1:] != rows[:-1]).any(axis=1)
    return rows[keep]


def make_backend(
    matcher: str, compiled: CompiledSet, productions: ProductionSet, *, memo_bytes: int = MEMO_BYTES
) -> IntBackend | ArrayBackend:
    """The backend of matcher ``matcher`` (one of :data:`MATCHERS`) for ``productions``;
    ``memo_bytes`` is the vectorised matcher's (:class:`~mrcps.array_matcher.ArrayMatcher`).

    Raises:
        ConfigError: an unknown matcher.
    """
    if matcher not in MATCHERS:
        raise ConfigError(f"unknown matcher {matcher!r}: expected one of {', '.join(MATCHERS)}")
    if matcher == "auto":
        matcher = "hash" if len(productions) <= AUTO_ARRAY_THRESHOLD else "numba"
        if matcher == "numba":
            return ArrayBackend(compiled, ArrayMatcher(compiled, memo_bytes=memo_bytes))
    if matcher == "reference":
        return IntBackend(compiled, ReferenceMatcher(productions))
    if matcher == "hash":
        return IntBackend(compiled, HashMatcher(compiled))
    return ArrayBackend(compiled, ArrayMatcher(compiled, use_numba=matcher == "numba", memo_bytes=memo_bytes))


def as_ints(ext: Any) -> list[int]:
    """An encoded posting (rows or ints) as ints."""
    return rows_to_ints(ext) if isinstance(ext, np.ndarray) else list(ext)

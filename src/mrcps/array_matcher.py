"""The vectorised matcher, :class:`ArrayMatcher`: conditions grouped by care mask in open-addressing
tables over ``uint64`` rows, probed with numpy or a compiled loop (numba); re-exported by
:mod:`mrcps.matching`.

Any width (``ceil(n/64)`` words a message). With numba it also builds the next list
(:meth:`ArrayMatcher.union`) and remembers how: a list it built is matched as its external rows
plus actions whose matched conditions were found once, when the set was compiled; external
postings seen again are prepared once, within :attr:`ArrayMatcher.memo_bytes`.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np
import numpy.typing as npt

from mrcps.errors import MissingExtraError, WidthError
from mrcps.matching import CompiledSet
from mrcps.message_list import Rows, ints_to_rows, words_for

__all__ = ["MEMO_BYTES", "ArrayMatcher"]

#: the default of :attr:`ArrayMatcher.memo_bytes`: 64 MiB of prepared postings
MEMO_BYTES = 64 << 20

_M64 = (1 << 64) - 1
# multiplicative hashing: one 64-bit multiply per word, the top 32 bits kept (shared with numpy and numba)
_HK = 0x9E3779B97F4A7C15


def _split(value: int, words: int) -> list[int]:
    return [(value >> (64 * (words - 1 - j))) & _M64 for j in range(words)]


def _hash_py(words: Sequence[int]) -> int:
    """A 32-bit hash of a row of 64-bit words (mirrored exactly by the numpy and numba code)."""
    h = 0
    for w in words:
        h = (h ^ w) * _HK & _M64
    return h >> 32


class ArrayMatcher:
    """Vectorised matching over ``uint64`` rows with one open-addressing table per mask group.

    Each group's table is small and is probed for every message before the next group's,
    so it stays in cache; with numba the loop is compiled, otherwise numpy probes all
    messages of a group at once.

    Args:
        compiled: the flattened production set.
        use_numba: run the compiled loop (requires numba); ``None`` uses it when installed.
        memo_bytes: bytes of prepared external postings kept for reuse (:attr:`memo_bytes`; 0
            prepares every posting afresh).

    Raises:
        MissingExtraError: ``use_numba=True`` without numba installed.
    """

    def __init__(self, compiled: CompiledSet, *, use_numba: bool | None = None, memo_bytes: int = MEMO_BYTES) -> None:
        #: bytes of prepared external postings kept for reuse; the least recently used go first
        self.memo_bytes = memo_bytes
        self.width = compiled.width
        self.words = w = words_for(compiled.width)
        by_group: list[list[int]] = [[] for _ in compiled.masks]
        for cid, g in enumerate(compiled.cond_group):
            by_group[g].append(cid)
        offsets, bits_of, max_probe = [0], [], []
        for members in by_group:
            bits = max(3, int(np.ceil(np.log2(max(1, 2 * len(members))))))
            bits_of.append(bits)
            offsets.append(offsets[-1] + (1 << bits))
        # a bitmap per group lets the usual case, a masked message matching no condition, skip the table
        fbits = min(24, max(9, int(np.ceil(np.log2(32 * max([1, *map(len, by_group)]))))))
        filters = np.zeros((len(by_group), (1 << fbits) // 32), dtype=np.uint32)
        table_cid = np.full(offsets[-1], -1, dtype=np.int32)
        table_val = np.zeros((offsets[-1], w), dtype=np.uint64)
        for g, members in enumerate(by_group):
            size, base = 1 << bits_of[g], offsets[g]
            longest = 0
            for cid in members:
                words = _split(compiled.cond_value[cid], w)
                h = _hash_py(words)
                slot, probe = h & (size - 1), 0
                f = h >> (32 - fbits)
                filters[g, f >> 5] |= np.uint32(1 << (f & 31))
                while table_cid[base + ((slot + probe) & (size - 1))] >= 0:
                    probe += 1
                at = base + ((slot + probe) & (size - 1))
                table_cid[at] = cid
                table_val[at] = words
                longest = max(longest, probe)
            max_probe.append(longest)
        self._table_cid, self._table_val = table_cid, table_val
        self._filters, self._fbits = filters, fbits
        self._offsets = np.array(offsets, dtype=np.int64)
        self._bits = np.array(bits_of, dtype=np.int64)
        self._max_probe = max_probe
        self._gmask = ints_to_rows(list(compiled.masks), compiled.width)
        flat, neg, ptr = [], [], [0]
        for pos_ids, neg_ids in zip(compiled.prod_pos, compiled.prod_neg, strict=True):
            flat += [*pos_ids, *neg_ids]
            neg += [False] * len(pos_ids) + [True] * len(neg_ids)
            ptr.append(len(flat))
        self._prod_cond = np.array(flat, dtype=np.int32)
        self._prod_neg = np.array(neg, dtype=np.bool_)
        self._prod_ptr = np.array(ptr, dtype=np.int32)
        self._n_cond = len(compiled.cond_value)
        self._index_triggers(compiled)
        self._prod_action = np.array(compiled.prod_action, dtype=np.int32)
        self._action_rows = _read_only(ints_to_rows(list(compiled.actions), compiled.width))
        module = _load_kernels() if use_numba in (None, True) else None
        if use_numba and module is None:
            raise MissingExtraError("fast", "numba", "the numba matcher")
        self._module = module
        self._forget()
        if module is not None:
            # the conditions each distinct action matches, once: a list's actions are then matched by lookup
            hit_row, hit_cid = module.hits(self._action_rows, *self.tables()[:7])
            order = np.argsort(hit_row, kind="stable")
            self._act_cid = hit_cid[order].astype(np.int32)
            self._act_ptr = np.searchsorted(hit_row[order], np.arange(len(self._action_rows) + 1)).astype(np.int32)
            self._action_slots = module.distinct(self._action_rows)[1]  # actions are distinct: slot -> action

    def _index_triggers(self, compiled: CompiledSet) -> None:
        """Index productions by their first positive condition, each with its other conditions beside it."""
        by_first = sorted((pos[0], p) for p, pos in enumerate(compiled.prod_pos) if pos)
        starts = np.searchsorted(np.array([c for c, _ in by_first], dtype=np.int64), np.arange(self._n_cond + 1))
        self._trig_ptr = starts.astype(np.int32)
        self._trig_prod = np.array([p for _, p in by_first], dtype=np.int32)
        rest: list[int] = []
        rest_ptr = [0]
        for _, p in by_first:
            rest += compiled.prod_pos[p][1:]
            rest += [-1 - c for c in compiled.prod_neg[p]]
            rest_ptr.append(len(rest))
        self._rest = np.array(rest, dtype=np.int32)
        self._rest_ptr = np.array(rest_ptr, dtype=np.int32)
        self._untriggered = np.array([p for p, pos in enumerate(compiled.prod_pos) if not pos], dtype=np.int32)

    def _forget(self) -> None:
        """Drop what the matcher remembers: the last list it built, the last mask, prepared postings."""
        self._built: tuple[Rows, npt.NDArray[np.int32], npt.NDArray[np.int32]] | None = None
        self._last: tuple[npt.NDArray[np.bool_], npt.NDArray[np.int32]] | None = None
        self._memo: OrderedDict[tuple[int, int], _Prepared] = OrderedDict()
        self._memo_size = 0
        self._seen: OrderedDict[tuple[int, int], None] = OrderedDict()

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_module"] = state["_module"] is not None  # a module does not pickle: remember if it ran
        for key in ("_built", "_last", "_memo", "_memo_size", "_seen"):
            del state[key]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        use = state.pop("_module")
        state.setdefault("memo_bytes", MEMO_BYTES)  # (pickled before it was a parameter)
        self.__dict__.update(state)
        self._action_rows = _read_only(self._action_rows)  # (an unpickled array is writable)
        self._module = _load_kernels() if use else None
        self._forget()

    @property
    def compiled_loop(self) -> bool:
        """Whether the numba kernel runs the match."""
        return self._module is not None

    def tables(self) -> tuple[Any, ...]:
        """The arrays the compiled kernels take, in their order."""
        return (
            self._gmask,
            self._offsets,
            self._bits,
            self._table_cid,
            self._table_val,
            self._filters,
            self._fbits,
            self._n_cond,
            self._prod_ptr,
            self._prod_cond,
            self._prod_neg,
        )

    def satisfied_mask(self, rows: Rows) -> npt.NDArray[np.bool_]:
        """Boolean per production: satisfied by the messages in ``rows`` (shape ``(N, W)``).

        A list that :meth:`union` built (that very array, still read-only) is not matched again:
        the conditions its external rows match were found when it was built, and those of its
        actions when the set was compiled.
        """
        module = self._module
        if module is None:
            matched = self._matched_numpy(rows)
            ok = matched[self._prod_cond] != self._prod_neg
            if not len(ok):
                return np.zeros(len(self._prod_ptr) - 1, dtype=np.bool_)
            return np.logical_and.reduceat(ok, self._prod_ptr[:-1])
        built = self._built
        if built is not None and rows is built[0] and not rows.flags.writeable:
            cids, acts = built[1], built[2]
        else:
            cids, acts = self._conditions(_read_only(np.ascontiguousarray(rows))), _NO_ACTIONS
        sat, idx = module.satisfied(
            cids,
            acts,
            self._act_ptr,
            self._act_cid,
            self._n_cond,
            self._trig_ptr,
            self._trig_prod,
            self._rest_ptr,
            self._rest,
            self._untriggered,
            self._prod_ptr,
            self._prod_cond,
            self._prod_neg,
        )
        self._last = (sat, idx)
        return sat  # type: ignore[no-any-return]

    def _conditions(self, rows: Rows) -> npt.NDArray[np.int32]:
        """The distinct conditions ``rows`` match, by the kernel of this width (a set compiles only that one)."""
        module = self._module
        assert module is not None  # only the compiled loop asks
        kernel = module.conditions_of_one_word if self.words == 1 else module.conditions_of_words
        return kernel(rows, *self.tables()[:7], self._n_cond)  # type: ignore[no-any-return]

    def union(self, ext: Rows, sat: npt.NDArray[np.bool_]) -> Rows:
        """The next list: the distinct rows of ``ext``, then the distinct actions of the satisfied productions.

        Each external posting is prepared once: its distinct rows, the conditions they match
        and the actions among them. A posting seen again (equal content, checked in full) reuses
        that, within :attr:`memo_bytes`; a new one costs one match of its rows.

        Args:
            ext: the external messages, shape ``(N, W)``.
            sat: a mask of satisfied productions (as :meth:`satisfied_mask` returns).

        Returns:
            Distinct rows, external ones first, read-only; :meth:`satisfied_mask` matches this
            array without probing its rows again.

        Raises:
            MissingExtraError: without numba (the engine's numpy path builds lists itself).
            WidthError: ``ext`` is not a ``uint64`` array of this width's words.
        """
        module = self._module
        if module is None:
            raise MissingExtraError("fast", "numba", "ArrayMatcher.union")
        if ext.dtype != np.uint64 or ext.ndim != 2 or ext.shape[1] != self.words:
            raise WidthError(
                f"encoded messages must be a uint64 array of shape (N, {self.words}), got {ext.dtype} {ext.shape}"
            )
        prepared = self._prepare(np.ascontiguousarray(ext))
        last = self._last
        idx = last[1] if last is not None and sat is last[0] else np.flatnonzero(sat).astype(np.int32)
        if prepared.actions is not None:
            union = module.union_distinct(prepared.rows, prepared.actions, idx, self._prod_action, self._action_rows)
        else:
            union = module.union_probing(prepared.rows, prepared.slots, idx, self._prod_action, self._action_rows)
        rows, acts = union
        rows.flags.writeable = False
        self._built = (rows, prepared.cids, acts)
        return rows  # type: ignore[no-any-return]

    #: how many postings seen once are remembered (by hash) so that a second sighting is kept
    memo_seen = 4096

    def _prepare(self, ext: Rows) -> _Prepared:
        module = self._module
        assert module is not None  # union checked it
        ext = _read_only(ext)  # rows reach the kernels read-only, as the feed's postings are: one specialisation
        key = (int(module.content_hash(ext)), len(ext)) if self.memo_bytes > 0 else None
        hit = self._memo.get(key) if key is not None else None
        if (
            key is not None
            and hit is not None
            and module.same_rows(hit.source if hit.source is not None else hit.rows, ext)
        ):
            if key in self._memo:  # (another thread sharing the matcher may have dropped it meanwhile)
                self._memo.move_to_end(key)
            return hit
        rows, slots = module.distinct(ext)
        rows.flags.writeable = False
        cids = self._conditions(rows)
        prepared = _Prepared(None if len(rows) == len(ext) else _read_only(ext.copy()), rows, cids, None, slots)
        if key is None:
            return prepared
        if key in self._seen:  # a posting that comes back: keep it, with the actions among its rows
            del self._seen[key]
            actions = module.lookup(rows, self._action_rows, self._action_slots)
            self._keep(key, _Prepared(prepared.source, rows, cids, actions, None))
        else:
            self._seen[key] = None
            if len(self._seen) > self.memo_seen:
                self._seen.popitem(last=False)
        return prepared

    def _keep(self, key: tuple[int, int], prepared: _Prepared) -> None:
        old = self._memo.pop(key, None)
        if old is not None:
            self._memo_size -= old.nbytes
        self._memo[key] = prepared
        self._memo_size += prepared.nbytes
        while self._memo_size > self.memo_bytes and self._memo:
            self._memo_size -= self._memo.popitem(last=False)[1].nbytes

    def _matched_numpy(self, rows: Rows) -> npt.NDArray[np.bool_]:
        matched = np.zeros(self._n_cond, dtype=np.bool_)
        if not len(rows):
            return matched
        for g, gmask in enumerate(self._gmask):
            masked = rows & gmask  # (N, W)
            h64 = np.zeros(len(rows), dtype=np.uint64)
            for j in range(self.words):
                h64 = (h64 ^ masked[:, j]) * np.uint64(_HK)
            h = (h64 >> np.uint64(32)).astype(np.uint32)
            f = h >> np.uint32(32 - self._fbits)
            keep = ((self._filters[g][f >> np.uint32(5)] >> (f & np.uint32(31))) & np.uint32(1)).astype(np.bool_)
            h, masked = h[keep], masked[keep]
            bits, base = int(self._bits[g]), int(self._offsets[g])
            slot = (h & np.uint32((1 << bits) - 1)).astype(np.int64)
            for _ in range(self._max_probe[g] + 1):
                if not len(slot):
                    break
                at = base + (slot & ((1 << bits) - 1))
                cid = self._table_cid[at]
                empty = cid < 0
                if self.words == 1:
                    same = self._table_val[at, 0] == masked[:, 0]
                else:
                    same = (self._table_val[at] == masked).all(axis=1)
                hit = ~empty & same
                matched[cid[hit]] = True
                going = ~(empty | hit)  # a probe sequence ends at a hit or an empty slot
                slot, masked = slot[going] + 1, masked[going]
        return matched

    def satisfied_ints(self, messages: Sequence[int]) -> list[int]:
        """Indices (ascending) of the productions satisfied by ``messages``."""
        rows = ints_to_rows(list(messages), self.width)
        return [int(i) for i in np.flatnonzero(self.satisfied_mask(rows))]


_NO_ACTIONS = np.empty(0, dtype=np.int32)


def _read_only(rows: Rows) -> Rows:
    """``rows``, or a read-only view of them. Numba compiles a kernel apart for read-only and writable
    arrays; the feed's postings are read-only, so every row array reaches the kernels read-only."""
    if not rows.flags.writeable:
        return rows
    view = rows.view()
    view.flags.writeable = False
    return view


@dataclass(frozen=True, slots=True)
class _Prepared:
    """An external posting made ready for lists: its distinct rows and the conditions they match.

    ``source`` is the posting as given when it held duplicates (to recognise it), else ``None``.
    A kept posting also knows the actions among its rows (``actions``); a posting prepared for
    one step has the rows' hash ``slots`` instead, to look actions up in.
    """

    source: Rows | None
    rows: Rows
    cids: npt.NDArray[np.int32]
    actions: npt.NDArray[np.int32] | None
    slots: npt.NDArray[np.int32] | None

    @property
    def nbytes(self) -> int:
        """Memory held."""
        arrays = (self.source, self.rows, self.cids, self.actions, self.slots)
        return sum(a.nbytes for a in arrays if a is not None)


def _load_kernels() -> ModuleType | None:
    try:
        from mrcps import _kernels
    except ImportError:
        return None
    return _kernels

"""Compiled matching loops (numba), used by :class:`mrcps.array_matcher.ArrayMatcher` when installed.

Importing this module fails with ImportError when numba is missing; the caller
then falls back to numpy. ``match`` computes exactly what
``ArrayMatcher._matched_numpy`` and the production reduction compute, every production
against a whole list; it is kept as the reference of the step's fast path:

* ``distinct``, ``conditions_of_one_word`` (``conditions_of_words`` for wider messages) and ``lookup``
  prepare an external posting: its distinct rows, the conditions they match, the actions among them;
* ``union_distinct`` (``union_probing`` for a posting whose actions are not looked up yet)
  appends the satisfied productions' actions to those rows: the next list;
* ``satisfied`` evaluates only the productions whose first positive condition matched, from
  the posting's conditions and the actions' conditions (found once by ``hits``).

The probing hash is the one of ``array_matcher._hash_py``: one 64-bit multiply per word, top 32
bits kept.
"""

from __future__ import annotations

import sys
from typing import Any

import numba
import numba.core.event
import numpy as np

__all__ = ["announce_first_compile", "jit"]


class _FirstCompile(numba.core.event.Listener):
    """Says once on stderr that numba compiles the kernels of a module (a cache miss: the first run)."""

    def __init__(self, what: str, module: str) -> None:
        self.what, self.module, self.said = what, module, False

    def on_start(self, event: Any) -> None:
        if self.said:
            return
        dispatcher = (event.data or {}).get("dispatcher")
        if getattr(getattr(dispatcher, "py_func", None), "__module__", None) == self.module:
            self.said = True
            print(f"compiling {self.what} (numba, first run; cached afterwards) ...", file=sys.stderr, flush=True)

    def on_end(self, event: Any) -> None:
        """Nothing: one line when the compiling starts is enough."""


def announce_first_compile(what: str, module: str) -> None:
    """Print ``compiling WHAT (numba, first run; cached afterwards) ...`` on stderr the first time, in
    this process, numba compiles (rather than loads from its cache) a kernel defined in ``module``."""
    numba.core.event.register("numba:compile", _FirstCompile(what, module))  # type: ignore[no-untyped-call]


def jit(*, entry: bool, nogil: bool = False) -> Any:
    """``numba.njit(cache=True)`` without the wrappers no caller needs.

    Beside a kernel numba compiles a C-callable wrapper (for code that takes its address: none
    here) and a Python wrapper that unboxes every argument. An ``entry`` kernel, called from
    Python, keeps the second; a helper only other kernels call needs neither. Leaving them out
    takes about a third off a first run (``benchmarks/compile_time.py``).
    """
    options: dict[str, Any] = {"cache": True, "nogil": nogil, "no_cfunc_wrapper": True}
    if not entry:
        options["no_cpython_wrapper"] = True
    return numba.njit(**options)


announce_first_compile("the matcher's kernels", __name__)

_HK = np.uint64(0x9E3779B97F4A7C15)
_HK2 = np.uint64(0xC2B2AE3D27D4EB4F)
_S32 = np.uint64(32)
_Z = np.uint64(0)
_U5 = np.uint32(5)
_U31 = np.uint32(31)
_U1 = np.uint32(1)

_entry = jit(entry=True, nogil=True)
_helper = jit(entry=False, nogil=True)
#: a helper inlined into its callers by numba itself (its IR, before LLVM): for the hot loops
_inline = numba.njit(cache=True, nogil=True, inline="always")


@_inline
def _probe(base, size_mask, slot, table_cid, table_val, masked):  # type: ignore[no-untyped-def]
    """Linear probing in one group's table: the condition whose value equals ``masked``, or -1."""
    n_words = masked.shape[0]
    while True:
        at = base + (slot & size_mask)
        cid = table_cid[at]
        if cid < 0:
            return -1
        same = True
        for j in range(n_words):
            if table_val[at, j] != masked[j]:
                same = False
                break
        if same:
            return cid
        slot += 1


@_inline
def _masked_hash(rows, i, gmask, g, masked):  # type: ignore[no-untyped-def]
    """Row ``i`` of ``rows`` under group ``g``'s mask, written to ``masked``, and its 32-bit hash."""
    h64 = _Z
    for j in range(masked.shape[0]):
        masked[j] = rows[i, j] & gmask[g, j]
        h64 = (h64 ^ masked[j]) * _HK
    return np.uint32(h64 >> _S32)


@_helper
def _match_one_word(rows0, gmask, offsets, bits, table_cid, table_val, filters, fshift, matched, mlist):  # type: ignore[no-untyped-def]
    """Marks in ``matched`` the conditions some row matches, listing them in ``mlist``; returns how many."""
    n_rows = rows0.shape[0]
    n_m = 0
    cand = np.empty(n_rows, dtype=np.int64)
    for g in range(gmask.shape[0]):
        m0 = gmask[g, 0]
        filt = filters[g]
        # branch-free pass (it vectorises): keep the rows whose bitmap bit is set
        k = 0
        for i in range(n_rows):
            f = np.uint32(np.uint32(((rows0[i] & m0) * _HK) >> _S32) >> fshift)
            cand[k] = i
            k += (filt[f >> _U5] >> (f & _U31)) & _U1
        size_mask = (np.int64(1) << bits[g]) - 1
        base = offsets[g]
        for c in range(k):
            v = rows0[cand[c]] & m0
            slot = np.int64(np.uint32((v * _HK) >> _S32))
            while True:  # linear probing, as in _probe (kept inline: it is the hot loop)
                at = base + (slot & size_mask)
                cid = table_cid[at]
                if cid < 0:
                    break
                if table_val[at, 0] == v:
                    if not matched[cid]:
                        matched[cid] = True
                        mlist[n_m] = cid
                        n_m += 1
                    break
                slot += 1
    return n_m


@_helper
def _match_words(rows, gmask, offsets, bits, table_cid, table_val, filters, fshift, matched, mlist):  # type: ignore[no-untyped-def]
    """As :func:`_match_one_word`, for rows of several words."""
    n_rows, n_words = rows.shape
    n_m = 0
    masked = np.empty(n_words, dtype=np.uint64)
    for g in range(gmask.shape[0]):
        filt = filters[g]
        size_mask = (np.int64(1) << bits[g]) - 1
        for i in range(n_rows):
            h = _masked_hash(rows, i, gmask, g, masked)
            f = np.uint32(h >> fshift)
            if (filt[f >> _U5] >> (f & _U31)) & _U1:
                cid = _probe(offsets[g], size_mask, np.int64(h), table_cid, table_val, masked)
                if cid >= 0 and not matched[cid]:
                    matched[cid] = True
                    mlist[n_m] = cid
                    n_m += 1
    return n_m


@_entry
def match(rows, gmask, offsets, bits, table_cid, table_val, filters, fbits, n_cond, prod_ptr, prod_cond, prod_neg):  # type: ignore[no-untyped-def]
    """Boolean per production: satisfied by ``rows`` (shape ``(N, W)``). The plain kernel, kept as the reference."""
    matched = np.zeros(n_cond, dtype=np.bool_)
    mlist = np.empty(n_cond, dtype=np.int32)
    fshift = np.uint32(32 - fbits)
    if rows.shape[1] == 1:
        _match_one_word(rows[:, 0].copy(), gmask, offsets, bits, table_cid, table_val, filters, fshift, matched, mlist)
    else:
        _match_words(rows, gmask, offsets, bits, table_cid, table_val, filters, fshift, matched, mlist)
    n_prods = prod_ptr.shape[0] - 1
    sat = np.empty(n_prods, dtype=np.bool_)
    for p in range(n_prods):
        ok = True
        for k in range(prod_ptr[p], prod_ptr[p + 1]):
            if matched[prod_cond[k]] == prod_neg[k]:
                ok = False
                break
        sat[p] = ok
    return sat


@_helper
def _doubled(hit_row, hit_cid):  # type: ignore[no-untyped-def]
    """The two arrays at twice their length, the first part copied (a loop: ``np.concatenate`` and slice
    assignment compile much more)."""
    n = hit_row.shape[0]
    row = np.empty(2 * n, dtype=np.int64)
    cid = np.empty(2 * n, dtype=np.int32)
    for i in range(n):
        row[i] = hit_row[i]
        cid[i] = hit_cid[i]
    return row, cid


@_helper
def _hits_words(rows, gmask, offsets, bits, table_cid, table_val, filters, fshift, hit_row, hit_cid):  # type: ignore[no-untyped-def]
    """Every (row, condition) hit, written to ``hit_row``/``hit_cid`` (grown as needed)."""
    n_rows, n_words = rows.shape
    masked = np.empty(n_words, dtype=np.uint64)
    n_hits = 0
    for g in range(gmask.shape[0]):
        filt = filters[g]
        size_mask = (np.int64(1) << bits[g]) - 1
        base = offsets[g]
        for i in range(n_rows):
            h = _masked_hash(rows, i, gmask, g, masked)
            f = np.uint32(h >> fshift)
            if not (filt[f >> _U5] >> (f & _U31)) & _U1:
                continue
            cid = _probe(base, size_mask, np.int64(h), table_cid, table_val, masked)
            if cid >= 0:
                if n_hits == hit_row.shape[0]:
                    hit_row, hit_cid = _doubled(hit_row, hit_cid)
                hit_row[n_hits] = i
                hit_cid[n_hits] = cid
                n_hits += 1
    return hit_row[:n_hits], hit_cid[:n_hits]


@_entry
def hits(rows, gmask, offsets, bits, table_cid, table_val, filters, fbits):  # type: ignore[no-untyped-def]
    """All (row, condition) pairs where the row matches the condition, in no particular order."""
    fshift = np.uint32(32 - fbits)
    hit_row = np.empty(max(16, rows.shape[0]), dtype=np.int64)
    hit_cid = np.empty(max(16, rows.shape[0]), dtype=np.int32)
    return _hits_words(rows, gmask, offsets, bits, table_cid, table_val, filters, fshift, hit_row, hit_cid)


@_entry
def conditions_of_one_word(rows, gmask, offsets, bits, table_cid, table_val, filters, fbits, n_cond):  # type: ignore[no-untyped-def]
    """The distinct conditions that some row of ``rows`` (one word each) matches, in no particular order.

    A kernel apart from :func:`conditions_of_words`, so that a set compiles only the one its width needs.
    """
    matched = np.zeros(n_cond, dtype=np.bool_)
    mlist = np.empty(n_cond, dtype=np.int32)
    fshift = np.uint32(32 - fbits)
    rows0 = rows[:, 0].copy()
    n_m = _match_one_word(rows0, gmask, offsets, bits, table_cid, table_val, filters, fshift, matched, mlist)
    return mlist[:n_m].copy()


@_entry
def conditions_of_words(rows, gmask, offsets, bits, table_cid, table_val, filters, fbits, n_cond):  # type: ignore[no-untyped-def]
    """As :func:`conditions_of_one_word`, for rows of any number of words."""
    matched = np.zeros(n_cond, dtype=np.bool_)
    mlist = np.empty(n_cond, dtype=np.int32)
    fshift = np.uint32(32 - fbits)
    n_m = _match_words(rows, gmask, offsets, bits, table_cid, table_val, filters, fshift, matched, mlist)
    return mlist[:n_m].copy()


@_entry
def satisfied(  # type: ignore[no-untyped-def]
    cids,
    act_ids,
    act_ptr,
    act_cid,
    n_cond,
    trig_ptr,
    trig_prod,
    rest_ptr,
    rest,
    untriggered,
    prod_ptr,
    prod_cond,
    prod_neg,
):
    """Satisfied productions of a list whose rows match ``cids`` and whose actions are ``act_ids``.

    Action ``a`` matches the conditions ``act_cid[act_ptr[a]:act_ptr[a + 1]]``, found once
    when the set was compiled. A production can only hold when its first positive condition
    matched, so only those are evaluated: for condition ``c`` the productions
    ``trig_prod[t]``, ``t`` in ``trig_ptr[c]:trig_ptr[c + 1]``, each with its other conditions
    ``rest[rest_ptr[t]:rest_ptr[t + 1]]`` (``c`` positive, ``-1 - c`` negated), laid out in
    the order they are read. Productions without a positive condition (``untriggered``) are
    evaluated from ``prod_ptr``/``prod_cond``/``prod_neg``. Returns the boolean mask and the
    satisfied indices (in no particular order).
    """
    matched = np.zeros(n_cond, dtype=np.bool_)
    mlist = np.empty(n_cond, dtype=np.int32)
    n_m = 0
    for c in cids:
        if not matched[c]:
            matched[c] = True
            mlist[n_m] = c
            n_m += 1
    for a in act_ids:
        for k in range(act_ptr[a], act_ptr[a + 1]):
            c = act_cid[k]
            if not matched[c]:
                matched[c] = True
                mlist[n_m] = c
                n_m += 1
    n_prods = prod_ptr.shape[0] - 1
    sat = np.zeros(n_prods, dtype=np.bool_)
    idx = np.empty(n_prods, dtype=np.int32)
    n_sat = 0
    for i in range(n_m):
        c = mlist[i]
        for t in range(trig_ptr[c], trig_ptr[c + 1]):
            ok = True
            for k in range(rest_ptr[t], rest_ptr[t + 1]):
                r = rest[k]
                if (r >= 0) != matched[r if r >= 0 else -1 - r]:
                    ok = False
                    break
            if ok:
                p = trig_prod[t]
                sat[p] = True
                idx[n_sat] = p
                n_sat += 1
    for p in untriggered:
        ok = True
        for k in range(prod_ptr[p], prod_ptr[p + 1]):
            if matched[prod_cond[k]] == prod_neg[k]:
                ok = False
                break
        if ok:
            sat[p] = True
            idx[n_sat] = p
            n_sat += 1
    return sat, idx[:n_sat].copy()


@_helper
def _row_hash(rows, i):  # type: ignore[no-untyped-def]
    h = _Z
    for j in range(rows.shape[1]):
        h = (h ^ rows[i, j]) * _HK
    return h


@_helper
def _find(rows, i, table, slots):  # type: ignore[no-untyped-def]
    """Where row ``i`` of ``rows`` stands in ``table`` (distinct rows with their ``slots``), or -1."""
    size_mask = slots.shape[0] - 1
    bits = 0
    while (1 << bits) < slots.shape[0]:
        bits += 1
    slot = np.int64(_row_hash(rows, i) >> np.uint64(64 - bits))
    while True:
        k = slots[slot]
        if k < 0:
            return -1
        same = True
        for j in range(rows.shape[1]):
            if table[k, j] != rows[i, j]:
                same = False
                break
        if same:
            return k
        slot = (slot + 1) & size_mask


@_entry
def distinct(rows):  # type: ignore[no-untyped-def]
    """The distinct rows of ``rows`` in order of first occurrence, and their hash slots.

    ``slots`` has a power-of-two size ``2**b`` at least twice the rows; slot ``hash >> (64 - b)``
    of a row (probing linearly) holds its index in the result; free slots hold -1.
    """
    n, n_words = rows.shape
    bits = 4
    while (1 << bits) < 2 * n:
        bits += 1
    size_mask = (1 << bits) - 1
    shift = np.uint64(64 - bits)
    slots = np.full(1 << bits, -1, dtype=np.int32)
    out = np.empty((n, n_words), dtype=np.uint64)
    n_out = 0
    for i in range(n):
        slot = np.int64(_row_hash(rows, i) >> shift)
        while True:
            k = slots[slot]
            if k < 0:
                slots[slot] = n_out
                for j in range(n_words):
                    out[n_out, j] = rows[i, j]
                n_out += 1
                break
            same = True
            for j in range(n_words):
                if out[k, j] != rows[i, j]:
                    same = False
                    break
            if same:
                break
            slot = (slot + 1) & size_mask
    return out[:n_out].copy(), slots


@_entry
def lookup(rows, table, slots):  # type: ignore[no-untyped-def]
    """Where the rows of ``rows`` stand in ``table`` (distinct rows with their ``slots``, see :func:`distinct`).

    Rows that ``table`` does not hold are left out.
    """
    found = np.empty(rows.shape[0], dtype=np.int32)
    n = 0
    for i in range(rows.shape[0]):
        k = _find(rows, i, table, slots)
        if k >= 0:
            found[n] = k
            n += 1
    return found[:n].copy()


@_entry
def union_distinct(ext, ext_acts, sat_idx, prod_action, action_rows):  # type: ignore[no-untyped-def]
    """The next list: the distinct rows ``ext``, then the distinct actions of the productions ``sat_idx``
    other than ``ext_acts`` (the actions among ``ext``).

    Returns the rows and the action index of each row after ``ext``.
    """
    n_ext, n_words = ext.shape
    out = np.empty((n_ext + sat_idx.shape[0], n_words), dtype=np.uint64)
    for i in range(n_ext):  # (a loop, not ``out[:n_ext] = ext``: a slice assignment compiles numba's shape-error text)
        for j in range(n_words):
            out[i, j] = ext[i, j]
    n_out = n_ext
    seen = np.zeros(action_rows.shape[0], dtype=np.bool_)
    for a in ext_acts:
        seen[a] = True
    act_ids = np.empty(sat_idx.shape[0], dtype=np.int32)
    n_act = 0
    for p in sat_idx:
        a = prod_action[p]
        if seen[a]:
            continue
        seen[a] = True
        for j in range(n_words):
            out[n_out, j] = action_rows[a, j]
        n_out += 1
        act_ids[n_act] = a
        n_act += 1
    return out[:n_out], act_ids[:n_act].copy()


@_entry
def union_probing(ext, slots, sat_idx, prod_action, action_rows):  # type: ignore[no-untyped-def]
    """As :func:`union_distinct` for a posting whose actions are not known: each distinct satisfied
    action is first looked up in ``ext``'s ``slots`` (see :func:`distinct`)."""
    checked = np.zeros(action_rows.shape[0], dtype=np.bool_)
    in_ext = np.empty(sat_idx.shape[0], dtype=np.int32)
    n_in = 0
    for p in sat_idx:
        a = prod_action[p]
        if checked[a]:
            continue
        checked[a] = True
        if _find(action_rows, np.int64(a), ext, slots) >= 0:  # an int64 row index, as lookup's: one specialisation
            in_ext[n_in] = a
            n_in += 1
    return union_distinct(ext, in_ext[:n_in], sat_idx, prod_action, action_rows)


@_entry
def content_hash(rows):  # type: ignore[no-untyped-def]
    """A 64-bit hash of all of ``rows``, position-dependent (a memo key; :func:`same_rows` decides equality).

    A sum of independent products, so that the loop vectorises.
    """
    flat = rows.reshape(-1)
    h = np.uint64(flat.shape[0])
    for i in range(flat.shape[0]):
        h += (flat[i] ^ (np.uint64(i) * _HK)) * _HK2
    return h ^ (h >> _S32)


@_entry
def same_rows(a, b):  # type: ignore[no-untyped-def]
    """Whether two row arrays are equal (a branch-free pass, so that it vectorises)."""
    if a.shape != b.shape:
        return False
    fa, fb = a.reshape(-1), b.reshape(-1)
    diff = _Z
    for i in range(fa.shape[0]):
        diff |= fa[i] ^ fb[i]
    return diff == _Z

"""Compiled matching loops (numba), used by :class:`mrcps.matching.ArrayMatcher` when installed.

Importing this module fails with ImportError when numba is missing; the caller
then falls back to numpy. ``match`` computes exactly what
``ArrayMatcher._matched_numpy`` and the production reduction compute; ``union``
builds the next list's distinct rows. The row hash is the one of
``matching._hash_py``: one 64-bit multiply per word, top 32 bits kept.
"""

from __future__ import annotations

import numba
import numpy as np

_HK = np.uint64(0x9E3779B97F4A7C15)
_S32 = np.uint64(32)
_Z = np.uint64(0)
_U5 = np.uint32(5)
_U31 = np.uint32(31)
_U1 = np.uint32(1)


@numba.njit(cache=True, nogil=True)
def _probe(base, size_mask, slot, table_cid, table_val, masked, matched):  # type: ignore[no-untyped-def]
    """Linear probing in one group's table; marks the condition whose value equals ``masked``."""
    n_words = masked.shape[0]
    while True:
        at = base + (slot & size_mask)
        cid = table_cid[at]
        if cid < 0:
            return
        same = True
        for j in range(n_words):
            if table_val[at, j] != masked[j]:
                same = False
                break
        if same:
            matched[cid] = True
            return
        slot += 1


@numba.njit(cache=True, nogil=True)
def _match_one_word(rows0, gmask, offsets, bits, table_cid, table_val, filters, fshift, matched):  # type: ignore[no-untyped-def]
    n_rows = rows0.shape[0]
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
                    matched[cid] = True
                    break
                slot += 1


@numba.njit(cache=True, nogil=True)
def _match_words(rows, gmask, offsets, bits, table_cid, table_val, filters, fshift, matched):  # type: ignore[no-untyped-def]
    n_rows, n_words = rows.shape
    masked = np.empty(n_words, dtype=np.uint64)
    for g in range(gmask.shape[0]):
        filt = filters[g]
        size_mask = (np.int64(1) << bits[g]) - 1
        for i in range(n_rows):
            h64 = _Z
            for j in range(n_words):
                masked[j] = rows[i, j] & gmask[g, j]
                h64 = (h64 ^ masked[j]) * _HK
            h = np.uint32(h64 >> _S32)
            f = np.uint32(h >> fshift)
            if (filt[f >> _U5] >> (f & _U31)) & _U1:
                _probe(offsets[g], size_mask, np.int64(h), table_cid, table_val, masked, matched)


@numba.njit(cache=True, nogil=True)
def match(rows, gmask, offsets, bits, table_cid, table_val, filters, fbits, n_cond, prod_ptr, prod_cond, prod_neg):  # type: ignore[no-untyped-def]
    """Boolean per production: satisfied by ``rows`` (shape ``(N, W)``)."""
    matched = np.zeros(n_cond, dtype=np.bool_)
    fshift = np.uint32(32 - fbits)
    if rows.shape[1] == 1:
        _match_one_word(rows[:, 0].copy(), gmask, offsets, bits, table_cid, table_val, filters, fshift, matched)
    else:
        _match_words(rows, gmask, offsets, bits, table_cid, table_val, filters, fshift, matched)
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


@numba.njit(cache=True, nogil=True)
def union(ext, sat, prod_action, action_rows):  # type: ignore[no-untyped-def]
    """Distinct rows of ``ext`` and of the satisfied productions' actions (external ones first)."""
    n_words = action_rows.shape[1]
    hit = np.zeros(action_rows.shape[0], dtype=np.bool_)
    n_act = 0
    for p in range(sat.shape[0]):
        if sat[p] and not hit[prod_action[p]]:
            hit[prod_action[p]] = True
            n_act += 1
    total = ext.shape[0] + n_act
    bits = 4
    while (1 << bits) < 2 * total:
        bits += 1
    size_mask = (1 << bits) - 1
    shift = np.uint64(64 - bits)
    slots = np.full(1 << bits, -1, dtype=np.int32)
    out = np.empty((total, n_words), dtype=np.uint64)
    n_out = 0
    if n_words == 1:
        for src in range(2):
            rows = ext if src == 0 else action_rows
            for i in range(rows.shape[0]):
                if src == 1 and not hit[i]:
                    continue
                v = rows[i, 0]
                slot = np.int64((v * _HK) >> shift)
                while True:
                    k = slots[slot]
                    if k < 0:
                        slots[slot] = n_out
                        out[n_out, 0] = v
                        n_out += 1
                        break
                    if out[k, 0] == v:
                        break
                    slot = (slot + 1) & size_mask
        return out[:n_out]
    for src in range(2):
        rows = ext if src == 0 else action_rows
        for i in range(rows.shape[0]):
            if src == 1 and not hit[i]:
                continue
            h = _Z
            for j in range(n_words):
                h = (h ^ rows[i, j]) * _HK
            slot = np.int64(h >> shift)
            while True:
                k = slots[slot]
                if k < 0:
                    slots[slot] = n_out
                    out[n_out] = rows[i]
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
    return out[:n_out]

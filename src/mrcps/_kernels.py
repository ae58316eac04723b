"""Compiled matching loop (numba), used by :class:`mrcps.matching.ArrayMatcher` when installed.

Importing this module fails with ImportError when numba is missing; the caller
then falls back to the numpy path. The loop computes exactly what
``ArrayMatcher._matched_numpy`` computes, one message at a time.
"""

from __future__ import annotations

import numba
import numpy as np

_K1 = np.uint64(0x9E3779B97F4A7C15)
_K2 = np.uint64(0xFF51AFD7ED558CCD)


@numba.njit(cache=True, nogil=True)
def _match(rows, gmask, table, shift, cond_group, cond_value, prod_ptr, prod_cond, prod_neg):  # type: ignore[no-untyped-def]
    n_rows, n_words = rows.shape
    n_groups = gmask.shape[0]
    size_mask = table.shape[0] - 1
    matched = np.zeros(cond_group.shape[0], dtype=np.bool_)
    masked = np.empty(n_words, dtype=np.uint64)
    sh = np.uint64(shift)
    for i in range(n_rows):
        for g in range(n_groups):
            h = np.uint64(g + 1) * _K1
            for j in range(n_words):
                masked[j] = rows[i, j] & gmask[g, j]
                h = (h ^ masked[j]) * _K2
                h ^= h >> np.uint64(29)
            slot = np.int64(h >> sh)
            while True:
                cid = table[slot & size_mask]
                if cid < 0:
                    break
                if cond_group[cid] == g:
                    same = True
                    for j in range(n_words):
                        if cond_value[cid, j] != masked[j]:
                            same = False
                            break
                    if same:
                        matched[cid] = True
                slot += 1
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


def match(rows, gmask, table, shift, cond_group, cond_value, prod_ptr, prod_cond, prod_neg):  # type: ignore[no-untyped-def]
    """Boolean per production: satisfied by ``rows``."""
    return _match(
        np.ascontiguousarray(rows), gmask, table, shift, cond_group, cond_value, prod_ptr, prod_cond, prod_neg
    )

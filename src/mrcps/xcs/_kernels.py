"""Compiled helpers for XCS (numba, the ``fast`` extra); :mod:`mrcps.xcs.system` falls back to numpy.

``deletion_index`` is the roulette wheel of DELETE FROM POPULATION over deletion votes, computed
exactly as the numpy path does.
"""

from __future__ import annotations

import numpy as np

from mrcps._kernels import announce_first_compile, jit

announce_first_compile("the XCS helpers", __name__)

_entry = jit(entry=True, nogil=True)


@_entry
def deletion_index(asz, num, fit, exp, size, theta_del, delta, u):  # type: ignore[no-untyped-def]
    """The index the roulette wheel picks for ``u`` in [0, 1), or -1 when the population holds no one."""
    total = 0
    fsum = 0.0
    for i in range(size):
        total += num[i]
        fsum += fit[i]
    if total == 0:
        return -1
    av = fsum / total
    votes = np.empty(size)
    vsum = 0.0
    for i in range(size):
        v = 0.0
        if num[i] > 0:
            v = asz[i] * num[i]
            per = fit[i] / num[i]
            if exp[i] > theta_del and per < delta * av:
                v = v * av / per if per > 0 else v * av / 1e-300
        votes[i] = v
        vsum += v
    point = u * vsum
    acc = 0.0
    for i in range(size):
        acc += votes[i]
        if acc > point:
            return i
    return size - 1


@_entry
def update_set(a_set, payoff, exp, pred, err, asz, num, fit, beta, epsilon_0, alpha, nu):  # type: ignore[no-untyped-def]
    """UPDATE SET and UPDATE FITNESS of Butz & Wilson for the live members of ``a_set``, in place.

    Returns the live members (the numpy path's ``a_set[num[a_set] > 0]``).
    """
    live = a_set[num[a_set] > 0]
    size = 0.0
    for i in live:
        size += num[i]
    acc_sum = 0.0
    kappa = np.empty(live.shape[0])
    for n in range(live.shape[0]):
        i = live[n]
        exp[i] += 1
        rate = 1.0 / exp[i] if exp[i] < 1.0 / beta else beta
        pred[i] += rate * (payoff - pred[i])
        err[i] += rate * (abs(payoff - pred[i]) - err[i])
        asz[i] += rate * (size - asz[i])
        k = 1.0 if err[i] < epsilon_0 else alpha * (err[i] / epsilon_0) ** (-nu)
        kappa[n] = k * num[i]
        acc_sum += kappa[n]
    for n in range(live.shape[0]):
        i = live[n]
        fit[i] += beta * (kappa[n] / acc_sum - fit[i])
    return live

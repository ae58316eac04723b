"""Internal: compiled helpers for XCS (numba, the ``fast`` extra); :mod:`mrcps.xcs.system` falls back to numpy.

``deletion_index`` is the roulette wheel of DELETE FROM POPULATION over deletion votes, computed
exactly as the numpy path does.
"""

from __future__ import annotations

import numpy as np

from mrcps._kernels import announce_first_compile, jit

announce_first_compile("the XCS helpers", __name__)

_entry = jit(entry=True, nogil=True)
_helper = jit(entry=False, nogil=True)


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
    update_members(live, live.shape[0], payoff, exp, pred, err, asz, num, fit, beta, epsilon_0, alpha, nu)
    return live


@_helper
def update_members(members, n, payoff, exp, pred, err, asz, num, fit, beta, epsilon_0, alpha, nu):  # type: ignore[no-untyped-def]
    """UPDATE SET, then UPDATE FITNESS (Butz & Wilson 2002) of ``members[:n]``, in place: the one
    update of :func:`update_set` and of the compiled multiplexer loop (:mod:`mrcps.xcs._fast`)."""
    size = 0.0
    for j in range(n):
        size += num[members[j]]
    acc_sum = 0.0
    for j in range(n):
        i = members[j]
        exp[i] += 1
        rate = 1.0 / exp[i] if exp[i] < 1.0 / beta else beta
        pred[i] += rate * (payoff - pred[i])
        err[i] += rate * (abs(payoff - pred[i]) - err[i])
        asz[i] += rate * (size - asz[i])
        acc_sum += _accuracy(err[i], epsilon_0, alpha, nu) * num[i]
    for j in range(n):
        i = members[j]
        fit[i] += beta * (_accuracy(err[i], epsilon_0, alpha, nu) * num[i] / acc_sum - fit[i])


@_helper
def _accuracy(err, epsilon_0, alpha, nu):  # type: ignore[no-untyped-def]
    """κ: 1 below the error threshold ε₀, else α (ε / ε₀)^−ν."""
    return 1.0 if err < epsilon_0 else alpha * (err / epsilon_0) ** (-nu)

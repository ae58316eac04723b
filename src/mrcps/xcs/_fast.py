"""Internal: whole single-step problems compiled (numba, the ``fast`` extra): the multiplexer loop of ``mrcps xcs``.

:func:`run_mux` runs explore problems, each followed by an exploit problem, on the population
arrays of :class:`mrcps.xcs.system.XCS` in place, with the same steps as its Python methods
(Butz & Wilson 2002): match set with covering, prediction array, action, UPDATE SET with
action-set subsumption, the GA with GA subsumption, insertion and deletion. The situations are
drawn inside (a random multiplexer input), so a problem makes no call into Python: for the
6-multiplexer the per-problem overhead of the interpreter was the whole cost.

Random numbers come from a splitmix64 generator whose state lives in a one-element ``uint64``
array held by the caller: one seed gives one run, and a run can be continued block by block.

Dead classifiers (numerosity 0) are left in place during a problem, so that the indices of the
action set stay valid, and are dropped at the start of the next one, as in the Python path.
"""

from __future__ import annotations

import numpy as np

from mrcps._kernels import announce_first_compile, jit
from mrcps.xcs._kernels import update_members

announce_first_compile("the XCS kernels", __name__)

# integer parameters (ip) and float parameters (fp), in this order
IP_N, IP_THETA_GA, IP_THETA_DEL, IP_THETA_SUB, IP_THETA_MNA, IP_GA_SUB, IP_AS_SUB, IP_CROSS, IP_SELECT = range(9)
FP_BETA, FP_ALPHA, FP_EPS0, FP_NU, FP_CHI, FP_MU, FP_DELTA, FP_PHASH, FP_PI, FP_EI, FP_FI, FP_TAU = range(12)
# state (st): size, t, dead, total numerosity
ST_SIZE, ST_T, ST_DEAD, ST_TOTAL = range(4)
CROSS_TWO_POINT, CROSS_UNIFORM = 0, 1
SELECT_ROULETTE, SELECT_TOURNAMENT = 0, 1

# run_mux (and _mux_answer, which the tests call) are called from Python; the rest only from kernels.
# The small helpers are plain kernels, not ``inline="always"``: numba's inliner types and lowers a
# copy at every call site (the first compile took longer), while LLVM inlines the calls anyway (the
# problems run as fast). Counters handed to a kernel start as ``np.int64(0)``.
_entry = jit(entry=True)
_helper = jit(entry=False)


@_helper
def _next(rs):  # type: ignore[no-untyped-def]
    """splitmix64 (Steele, Lea & Flood 2014): the next 64 random bits."""
    z = rs[0] + np.uint64(0x9E3779B97F4A7C15)
    rs[0] = z
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@_helper
def _rand(rs):  # type: ignore[no-untyped-def]
    """A float in [0, 1)."""
    return float(_next(rs) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@_helper
def _randint(rs, n):  # type: ignore[no-untyped-def]
    return min(int(_rand(rs) * n), n - 1)


@_helper
def _bits_with_prob(rs, n, p):  # type: ignore[no-untyped-def]
    """An n-bit word whose bits are each 1 with probability p (bit n-1 is the first input)."""
    w = np.uint64(0)
    for _ in range(n):
        w = (w << np.uint64(1)) | np.uint64(1 if _rand(rs) < p else 0)
    return w


@_helper
def _popcount(x):  # type: ignore[no-untyped-def]
    c = 0
    while x:
        x &= x - np.uint64(1)
        c += 1
    return c


@_helper
def _compact(mask, value, action, pred, err, fit, num, asz, exp, ts, st):  # type: ignore[no-untyped-def]
    j = 0
    for i in range(st[ST_SIZE]):
        if num[i] > 0:
            if j != i:
                mask[j], value[j], action[j] = mask[i], value[i], action[i]
                pred[j], err[j], fit[j] = pred[i], err[i], fit[i]
                num[j], asz[j], exp[j], ts[j] = num[i], asz[i], exp[i], ts[i]
            j += 1
    st[ST_SIZE] = j
    st[ST_DEAD] = 0


@_helper
def _add(mask, value, action, pred, err, fit, num, asz, exp, ts, st, m, v, a, p, e, f):  # type: ignore[no-untyped-def]
    i = st[ST_SIZE]
    mask[i], value[i], action[i] = m, v, a
    pred[i], err[i], fit[i] = p, e, f
    num[i], asz[i], exp[i], ts[i] = 1, 1.0, 0, st[ST_T]
    st[ST_SIZE] = i + 1
    st[ST_TOTAL] += 1
    return i


@_helper
def _vote(i, fit, num, asz, exp, av, ip, fp):  # type: ignore[no-untyped-def]
    """Classifier ``i``'s deletion vote: action-set size times numerosity, raised for an
    experienced one whose fitness per micro-classifier is below delta times the mean."""
    v = asz[i] * num[i]
    per = fit[i] / num[i]
    if exp[i] > ip[IP_THETA_DEL] and per < fp[FP_DELTA] * av:
        v = v * av / per if per > 0 else v * av / 1e-300
    return v


@_helper
def _delete(rs, fit, num, asz, exp, st, ip, fp):  # type: ignore[no-untyped-def]
    """DELETE FROM POPULATION: while more than N microclassifiers, one goes by deletion vote."""
    while st[ST_TOTAL] > ip[IP_N]:
        s = st[ST_SIZE]
        fsum = 0.0
        for i in range(s):
            fsum += fit[i]
        av = fsum / st[ST_TOTAL]
        vsum = 0.0
        for i in range(s):
            if num[i] > 0:
                vsum += _vote(i, fit, num, asz, exp, av, ip, fp)
        point = _rand(rs) * vsum
        acc = 0.0
        pick = -1
        for i in range(s):
            if num[i] > 0:
                acc += _vote(i, fit, num, asz, exp, av, ip, fp)
                pick = i
                if acc > point:
                    break
        st[ST_TOTAL] -= 1
        if num[pick] > 1:
            num[pick] -= 1
        else:
            num[pick] = 0
            fit[pick] = 0.0
            asz[pick] = 0.0
            st[ST_DEAD] += 1


@_helper
def _match(sigma, mask, value, action, num, st, k, mset, counts):  # type: ignore[no-untyped-def]
    """The match set into ``mset``; returns its length and fills ``counts`` per action."""
    for a in range(k):
        counts[a] = 0
    n = 0
    for i in range(st[ST_SIZE]):
        if (sigma & mask[i]) == value[i] and num[i] > 0:
            mset[n] = i
            n += 1
            counts[action[i]] += 1
    return n


@_helper
def _match_set(rs, sigma, nbits, k, mask, value, action, pred, err, fit, num, asz, exp, ts, st, ip, fp, mset, counts):  # type: ignore[no-untyped-def]
    """GENERATE MATCH SET with covering until θ_mna actions are present."""
    while True:
        n = _match(sigma, mask, value, action, num, st, k, mset, counts)
        present = 0
        for a in range(k):
            if counts[a] > 0:
                present += 1
        if present >= ip[IP_THETA_MNA]:
            return n
        missing = k - present
        r = _randint(rs, missing)
        a = 0
        for b in range(k):
            if counts[b] == 0:
                if r == 0:
                    a = b
                    break
                r -= 1
        if st[ST_SIZE] >= mask.shape[0]:
            _compact(mask, value, action, pred, err, fit, num, asz, exp, ts, st)
        m = _bits_with_prob(rs, nbits, 1.0 - fp[FP_PHASH])
        _add(
            mask, value, action, pred, err, fit, num, asz, exp, ts, st, m, sigma & m, a, fp[FP_PI], fp[FP_EI], fp[FP_FI]
        )
        _delete(rs, fit, num, asz, exp, st, ip, fp)


@_helper
def _more_general(gm, gv, sm, sv):  # type: ignore[no-untyped-def]
    return _popcount(gm) < _popcount(sm) and (gm & sm) == gm and (sv & gm) == gv


@_helper
def _update_set(aset, na, payoff, mask, value, pred, err, fit, num, asz, exp, st, ip, fp, rs):  # type: ignore[no-untyped-def]
    """UPDATE SET, UPDATE FITNESS, then action-set subsumption."""
    update_members(aset, na, payoff, exp, pred, err, asz, num, fit, fp[FP_BETA], fp[FP_EPS0], fp[FP_ALPHA], fp[FP_NU])
    if ip[IP_AS_SUB]:
        best = -1
        best_c = 0
        for j in range(na):
            i = aset[j]
            if exp[i] > ip[IP_THETA_SUB] and err[i] < fp[FP_EPS0]:
                c = _popcount(mask[i])
                if best < 0 or c < best_c or (c == best_c and _rand(rs) < 0.5):
                    best, best_c = i, c
        if best >= 0:
            for j in range(na):
                i = aset[j]
                if i != best and num[i] > 0 and _more_general(mask[best], value[best], mask[i], value[i]):
                    num[best] += num[i]
                    num[i] = 0
                    fit[i] = 0.0
                    asz[i] = 0.0
                    st[ST_DEAD] += 1


@_helper
def _select(rs, aset, na, fit, num, ip, fp):  # type: ignore[no-untyped-def]
    """A parent: roulette wheel on fitness, or a tournament (Butz, Sastry & Goldberg 2005): each
    microclassifier enters with probability τ, the highest fitness per microclassifier wins."""
    if ip[IP_SELECT] == SELECT_TOURNAMENT:
        tau = fp[FP_TAU]
        while True:
            winner = -1
            maxf = 0.0
            for j in range(na):
                i = aset[j]
                if num[i] <= 0:
                    continue
                f = fit[i] / num[i]
                if (winner < 0 or f > maxf) and _rand(rs) < 1.0 - (1.0 - tau) ** num[i]:
                    winner, maxf = i, f
            if winner >= 0:
                return winner
    fsum = 0.0
    for j in range(na):
        fsum += fit[aset[j]]
    point = _rand(rs) * fsum
    acc = 0.0
    last = aset[0]
    for j in range(na):
        i = aset[j]
        if num[i] <= 0:
            continue
        last = i
        acc += fit[i]
        if acc > point:
            return i
    return last


@_helper
def _insert(mask, value, action, pred, err, fit, num, asz, exp, ts, st, m, v, a, p, e, f):  # type: ignore[no-untyped-def]
    for i in range(st[ST_SIZE]):
        if num[i] > 0 and mask[i] == m and value[i] == v and action[i] == a:
            num[i] += 1
            st[ST_TOTAL] += 1
            return
    if st[ST_SIZE] >= mask.shape[0]:
        _compact(mask, value, action, pred, err, fit, num, asz, exp, ts, st)
    _add(mask, value, action, pred, err, fit, num, asz, exp, ts, st, m, v, a, p, e, f)


@_helper
def _run_ga(rs, sigma, nbits, k, aset, na, mask, value, action, pred, err, fit, num, asz, exp, ts, st, ip, fp):  # type: ignore[no-untyped-def]
    """RUN GA in the action set when its mean time stamp is θ_GA old."""
    tsum = 0.0
    nsum = 0.0
    live = 0
    for j in range(na):
        i = aset[j]
        if num[i] > 0:
            tsum += ts[i] * num[i]
            nsum += num[i]
            live += 1
    if live == 0 or st[ST_T] - tsum / nsum <= ip[IP_THETA_GA]:
        return
    for j in range(na):
        ts[aset[j]] = st[ST_T]
    p1 = _select(rs, aset, na, fit, num, ip, fp)
    p2 = _select(rs, aset, na, fit, num, ip, fp)
    m1, v1, a1 = mask[p1], value[p1], action[p1]
    m2, v2, a2 = mask[p2], value[p2], action[p2]
    pr1, e1, f1 = pred[p1], err[p1], fit[p1]
    pr2, e2, f2 = pred[p2], err[p2], fit[p2]
    if _rand(rs) < fp[FP_CHI]:
        if ip[IP_CROSS] == CROSS_UNIFORM:
            seg = _bits_with_prob(rs, nbits, 0.5)
        else:
            x = _randint(rs, nbits + 1)
            y = _randint(rs, nbits + 1)
            if x > y:
                x, y = y, x
            seg = ((np.uint64(1) << np.uint64(y)) - np.uint64(1)) ^ ((np.uint64(1) << np.uint64(x)) - np.uint64(1))
        m1, m2 = (m1 & ~seg) | (m2 & seg), (m2 & ~seg) | (m1 & seg)
        v1, v2 = (v1 & ~seg) | (v2 & seg), (v2 & ~seg) | (v1 & seg)
        pr1 = pr2 = (pred[p1] + pred[p2]) / 2
        e1 = e2 = (err[p1] + err[p2]) / 2
        f1 = f2 = (fit[p1] + fit[p2]) / 2
    parents = (p1, p2)
    pm = (mask[p1], mask[p2])
    pv = (value[p1], value[p2])
    pa = (action[p1], action[p2])
    for c in range(2):
        if c == 0:
            m, v, a, p, e, f = m1, v1, a1, pr1, e1, f1
        else:
            m, v, a, p, e, f = m2, v2, a2, pr2, e2, f2
        f *= 0.1
        mut = _bits_with_prob(rs, nbits, fp[FP_MU])  # niche mutation
        v = (v & ~mut) | (sigma & mut & ~m)
        m = m ^ mut
        if k > 1 and _rand(rs) < fp[FP_MU]:
            b = _randint(rs, k - 1)
            a = b if b < a else b + 1
        done = False
        if ip[IP_GA_SUB]:
            for q in range(2):
                i = parents[q]
                if (
                    num[i] > 0
                    and a == pa[q]
                    and exp[i] > ip[IP_THETA_SUB]
                    and err[i] < fp[FP_EPS0]
                    and _more_general(pm[q], pv[q], m, v)
                ):
                    num[i] += 1
                    st[ST_TOTAL] += 1
                    done = True
                    break
        if not done:
            _insert(mask, value, action, pred, err, fit, num, asz, exp, ts, st, m, v, a, p, e, f)
        _delete(rs, fit, num, asz, exp, st, ip, fp)


@_entry
def _mux_answer(sigma, nbits, address_bits):  # type: ignore[no-untyped-def]
    """The data bit the address selects; input 0 (the most significant bit of σ) comes first."""
    address = int(sigma >> np.uint64(nbits - address_bits))
    return int((sigma >> np.uint64(nbits - 1 - address_bits - address)) & np.uint64(1))


@_entry
def run_mux(  # type: ignore[no-untyped-def]
    problems,
    nbits,
    address_bits,
    reward,
    k,
    mask,
    value,
    action,
    pred,
    err,
    fit,
    num,
    asz,
    exp,
    ts,
    st,
    ip,
    fp,
    rs,
    out,
):
    """``problems`` explore problems each followed by an exploit problem; ``out[i]`` is 1 when the
    i-th exploit problem was answered correctly."""
    cap = mask.shape[0]
    mset = np.empty(cap, dtype=np.int64)
    aset = np.empty(cap, dtype=np.int64)
    counts = np.zeros(k, dtype=np.int64)
    pa_num = np.zeros(k)
    pa_den = np.zeros(k)
    for t in range(problems):
        for explore in (True, False):
            if st[ST_DEAD] > 0:
                _compact(mask, value, action, pred, err, fit, num, asz, exp, ts, st)
            sigma = _next(rs) >> np.uint64(64 - nbits)
            n = _match_set(
                rs, sigma, nbits, k, mask, value, action, pred, err, fit, num, asz, exp, ts, st, ip, fp, mset, counts
            )
            if explore:
                present = np.int64(0)  # not the literal 0: numba would compile _randint for Literal[int](0) too
                for b in range(k):
                    present += 1 if counts[b] > 0 else 0
                r = _randint(rs, present)  # a random action among those in the match set
                a = 0
                for b in range(k):
                    if counts[b] > 0:
                        if r == 0:
                            a = b
                            break
                        r -= 1
            else:
                for b in range(k):
                    pa_num[b] = 0.0
                    pa_den[b] = 0.0
                for j in range(n):
                    i = mset[j]
                    pa_num[action[i]] += pred[i] * fit[i]
                    pa_den[action[i]] += fit[i]
                a = -1
                best = 0.0
                for b in range(k):
                    if counts[b] > 0:
                        v = pa_num[b] / pa_den[b] if pa_den[b] > 0 else 0.0
                        if a < 0 or v > best:
                            a, best = b, v
            correct = a == _mux_answer(sigma, nbits, address_bits)
            if not explore:
                out[t] = 1 if correct else 0
                continue
            na = np.int64(0)  # (as ``present``: else _update_set and _run_ga compile twice, 7 s)
            for j in range(n):
                if action[mset[j]] == a:
                    aset[na] = mset[j]
                    na += 1
            _update_set(
                aset, na, reward if correct else 0.0, mask, value, pred, err, fit, num, asz, exp, st, ip, fp, rs
            )
            _run_ga(rs, sigma, nbits, k, aset, na, mask, value, action, pred, err, fit, num, asz, exp, ts, st, ip, fp)
            st[ST_T] += 1

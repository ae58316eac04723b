"""XCS following Butz & Wilson, "An algorithmic description of XCS" (2002), step by step.

The population is a set of macroclassifiers kept as parallel numpy arrays; a condition over
{0,1,#} is a (care mask, value) pair of ``uint64`` words, as in mrcps's matcher, so matching a
situation against the whole population is one vectorised ``(σ & mask) == value``. Inputs up to
64 bits (the 37-multiplexer fits). Every random choice draws from one seeded generator: one
seed gives one run.

Function names follow the paper's pseudo-code: ``generate_match_set``, ``generate_prediction_array``,
``select_action``, ``update_set``, ``update_fitness``, ``run_ga``, ``insert_in_population``,
``delete_from_population``, ``do_action_set_subsumption``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from mrcps.errors import ConfigError
from mrcps.xcs.classifier_set import I64, ClassifierSet
from mrcps.xcs.params import XCSParams

__all__ = ["XCS"]

_FAST: Any
try:  # whole multiplexer problems, compiled (the ``fast`` extra)
    from mrcps.xcs import _fast as _FAST
except ImportError:  # pragma: no cover - numpy path
    _FAST = None


@dataclass
class _Child:
    """An offspring in the making."""

    mask: int
    value: int
    action: int
    pred: float
    err: float
    fit: float


class XCS(ClassifierSet):
    """An XCS for ``n``-bit situations and ``actions`` actions: a :class:`~mrcps.xcs.classifier_set.ClassifierSet`
    (the population [P]) with the step, the update and the GA.

    Args:
        n: situation width (1..64).
        actions: number of actions.
        params: the parameters (``theta_mna`` defaults to ``actions``).
        seed: seeds every random choice.
    """

    #: the compiled multiplexer problems (:meth:`run_multiplexer`), or ``None`` without numba (the ``fast`` extra)
    FAST: ClassVar[Any] = _FAST

    def __init__(self, n: int, actions: int, params: XCSParams | None = None, seed: int | None = None) -> None:
        if not 1 <= n <= 64:
            raise ConfigError(f"XCS handles situations of 1..64 bits, got {n}")
        if actions < 1:
            raise ConfigError("XCS needs at least one action")
        self.n, self.k = n, actions
        self.p = params or XCSParams()
        self.theta_mna = self.p.theta_mna or actions
        self.rng = np.random.default_rng(seed)
        super().__init__(self.p.N + 8)
        self.t = 0
        self._weights = 1 << np.arange(min(n, 62) - 1, -1, -1, dtype=np.int64)  # first bit most significant
        # the compiled problems' own generator (splitmix64), seeded from the same seed
        self._rs = np.random.SeedSequence(seed).generate_state(1, np.uint64)

    # --- the step ------------------------------------------------------------------------------

    def _encode(self, situation: npt.ArrayLike) -> int:
        bits = np.asarray(situation).reshape(-1)
        if bits.shape[0] != self.n:
            raise ConfigError(f"a situation must have {self.n} bits, got {bits.shape[0]}")
        if self.n <= 62:
            return int((bits != 0).astype(np.int64) @ self._weights)
        v = 0
        for b in bits.tolist():
            v = (v << 1) | (1 if b else 0)
        return v

    def generate_match_set(self, sigma: int) -> I64:
        """Indices of the classifiers matching σ, covering until θ_mna actions are present."""
        self.compact()
        while True:
            s = self.size
            m = np.flatnonzero((np.uint64(sigma) & self.mask[:s]) == self.value[:s])
            if self.dead:  # deletions while covering left dead entries behind
                m = m[self.num[m] > 0]
            counts = np.bincount(self.action[m], minlength=self.k)
            if np.count_nonzero(counts) >= self.theta_mna:
                return m
            missing = np.flatnonzero(counts == 0).tolist()
            a = missing[int(self.rng.integers(len(missing)))]
            hashes = self.rng.random(self.n) < self.p.P_hash
            mask = 0
            for h in hashes.tolist():
                mask = (mask << 1) | (0 if h else 1)
            self.add(mask, sigma & mask, a, self.p.p_I, self.p.epsilon_I, self.p.F_I)
            self.delete_from_population()

    def generate_prediction_array(self, m: I64) -> npt.NDArray[np.float64]:
        """Fitness-weighted mean prediction per action (NaN for actions absent from M)."""
        acts = self.action[m]
        f = self.fit[m]
        num = np.bincount(acts, weights=self.pred[m] * f, minlength=self.k)
        den = np.bincount(acts, weights=f, minlength=self.k)
        present = np.bincount(acts, minlength=self.k) > 0
        pa = np.full(self.k, np.nan)
        pa[present] = num[present] / np.where(den[present] > 0, den[present], 1.0)
        return pa

    def select_action(self, pa: npt.NDArray[np.float64], explore: bool, p_explr: float = 1.0) -> int:
        """Random among present actions when exploring (with probability ``p_explr``), else the best."""
        present = np.flatnonzero(~np.isnan(pa))
        if explore and self.rng.random() < p_explr:
            return int(present[int(self.rng.integers(len(present)))])
        best = np.nanmax(pa)
        return int(present[np.flatnonzero(pa[present] == best)[0]])

    def update_set(self, a_set: I64, payoff: float) -> None:
        """Update exp, p, ε, as (MAM), fitness, then action-set subsumption (Butz & Wilson's order:
        the error is measured against the prediction just updated)."""
        if self.KERNELS is not None:
            p = self.p
            live = self.KERNELS.update_set(
                a_set,
                float(payoff),
                self.exp,
                self.pred,
                self.err,
                self.asz,
                self.num,
                self.fit,
                p.beta,
                p.epsilon_0,
                p.alpha,
                p.nu,
            )
            if p.do_action_set_subsumption:
                self.do_action_set_subsumption(live)
            return
        a_set = a_set[self.num[a_set] > 0]
        beta = self.p.beta
        exp = self.exp[a_set] + 1
        self.exp[a_set] = exp
        rate = np.where(exp < 1.0 / beta, 1.0 / exp, beta)
        pred = self.pred[a_set]
        pred += rate * (payoff - pred)
        self.pred[a_set] = pred
        err = self.err[a_set]
        err += rate * (np.abs(payoff - pred) - err)
        self.err[a_set] = err
        num = self.num[a_set]
        asz = self.asz[a_set]
        asz += rate * (float(num.sum()) - asz)
        self.asz[a_set] = asz
        self._update_fitness(a_set, err, num)
        if self.p.do_action_set_subsumption:
            self.do_action_set_subsumption(a_set)

    def update_fitness(self, a_set: I64) -> None:
        """Relative accuracy, shared by numerosity."""
        a_set = a_set[self.num[a_set] > 0]
        self._update_fitness(a_set, self.err[a_set], self.num[a_set])

    def _update_fitness(self, a_set: I64, err: npt.NDArray[np.float64], num: I64) -> None:
        ratio = np.maximum(err, self.p.epsilon_0) / self.p.epsilon_0  # >= 1 where the power is used
        kappa = np.where(err < self.p.epsilon_0, 1.0, self.p.alpha * ratio ** (-self.p.nu))
        weighted = kappa * num
        fit = self.fit[a_set]
        fit += self.p.beta * (weighted / float(np.cumsum(weighted)[-1]) - fit)  # sequential, as compiled
        self.fit[a_set] = fit

    def _could_subsume(self, i: int) -> bool:
        return bool(self.exp[i] > self.p.theta_sub and self.err[i] < self.p.epsilon_0)

    def _more_general(self, g: int, s_mask: int, s_value: int) -> bool:
        gm = int(self.mask[g])
        return (
            bin(gm).count("1") < bin(s_mask).count("1") and (gm & s_mask) == gm and (s_value & gm) == int(self.value[g])
        )

    def do_action_set_subsumption(self, a_set: I64) -> None:
        """The most general accurate, experienced classifier of A absorbs those it is more general than."""
        able = a_set[
            (self.num[a_set] > 0) & (self.exp[a_set] > self.p.theta_sub) & (self.err[a_set] < self.p.epsilon_0)
        ]
        if not len(able):
            return
        best = -1
        best_hash = -1
        hashes = self.n - np.bitwise_count(self.mask[able]).astype(np.int64)
        for i, h in zip(able.tolist(), hashes.tolist(), strict=True):  # ties broken at random, as in the paper
            if best < 0 or h > best_hash or (h == best_hash and self.rng.random() < 0.5):
                best, best_hash = i, h
        victims = [
            i for i in a_set.tolist() if i != best and self._more_general(best, int(self.mask[i]), int(self.value[i]))
        ]
        if not victims:
            return
        self.num[best] += int(self.num[victims].sum())
        for i in victims:
            self.remove(i)

    def run_ga(self, a_set: I64, sigma: int) -> None:
        """The GA in the action set (steady state), when its mean time stamp is θ_GA old."""
        a_set = a_set[self.num[a_set] > 0]
        if not len(a_set):
            return
        num = self.num[a_set]
        if self.t - float((self.ts[a_set] * num).sum()) / float(num.sum()) <= self.p.theta_GA:
            return
        self.ts[a_set] = self.t
        parents = [self._select_offspring(a_set) for _ in range(2)]
        kids = [
            _Child(
                int(self.mask[q]),
                int(self.value[q]),
                int(self.action[q]),
                float(self.pred[q]),
                float(self.err[q]),
                float(self.fit[q]),
            )
            for q in parents
        ]
        if self.rng.random() < self.p.chi:  # crossover of the conditions
            if self.p.crossover == "uniform":
                seg = 0
                for hit in (self.rng.random(self.n) < 0.5).tolist():
                    seg = (seg << 1) | int(hit)
            else:  # two-point
                x, y = sorted(int(v) for v in self.rng.integers(0, self.n + 1, size=2))
                seg = ((1 << y) - 1) ^ ((1 << x) - 1)
            a, b = kids
            a.mask, b.mask = (a.mask & ~seg) | (b.mask & seg), (b.mask & ~seg) | (a.mask & seg)
            a.value, b.value = (a.value & ~seg) | (b.value & seg), (b.value & ~seg) | (a.value & seg)
            pa, pb = parents
            for kid in kids:
                kid.pred = float(self.pred[pa] + self.pred[pb]) / 2
                kid.err = float(self.err[pa] + self.err[pb]) / 2
                kid.fit = float(self.fit[pa] + self.fit[pb]) / 2
        for kid in kids:
            kid.fit *= 0.1
            self._mutate(kid, sigma)
            if self.p.do_GA_subsumption:
                subsumer = next(
                    (
                        q
                        for q in parents
                        if kid.action == int(self.action[q])
                        and self._could_subsume(q)
                        and self._more_general(q, kid.mask, kid.value)
                    ),
                    None,
                )
                if subsumer is not None:
                    self.num[subsumer] += 1
                    self.delete_from_population()
                    continue
            self.insert_in_population(kid.mask, kid.value, kid.action, kid.pred, kid.err, kid.fit)
            self.delete_from_population()

    def _select_offspring(self, a_set: I64) -> int:
        if self.p.selection == "tournament":  # Butz, Sastry & Goldberg 2005
            num = self.num[a_set]
            per = self.fit[a_set] / num
            p_in = 1.0 - (1.0 - self.p.tau) ** num  # some of its microclassifiers enter, each with τ
            while True:
                inside = np.flatnonzero(self.rng.random(len(a_set)) < p_in)
                if len(inside):
                    return int(a_set[inside[int(np.argmax(per[inside]))]])
        f = self.fit[a_set]
        point = self.rng.random() * f.sum()
        return int(a_set[min(int(np.searchsorted(np.cumsum(f), point, side="right")), len(a_set) - 1)])

    def _mutate(self, kid: _Child, sigma: int) -> None:
        """Niche mutation: a mutated position becomes # or σ's bit; the action may change."""
        mut = 0
        for hit in (self.rng.random(self.n) < self.p.mu).tolist():
            mut = (mut << 1) | int(hit)
        mask, value = kid.mask, kid.value
        kid.mask = mask ^ mut
        kid.value = (value & ~mut) | (sigma & mut & ~mask)
        if self.k > 1 and self.rng.random() < self.p.mu:
            others = [a for a in range(self.k) if a != kid.action]
            kid.action = others[int(self.rng.integers(len(others)))]

    # --- problems --------------------------------------------------------------------------------

    def run_multiplexer(self, problems: int, address_bits: int, reward: float) -> npt.NDArray[np.int8]:
        """``problems`` explore problems of the multiplexer with ``address_bits`` address bits, each
        followed by an exploit problem, compiled whole (the ``fast`` extra); returns 1 per exploit
        problem answered correctly, else 0. The situations come from the compiled generator.

        Raises:
            ConfigError: numba is not installed, or the width is not a multiplexer's.
        """
        if self.FAST is None:
            raise ConfigError("compiled multiplexer problems need numba: pip install 'mrcps[fast]'")
        if self.n != address_bits + (1 << address_bits):
            raise ConfigError(
                f"a multiplexer of {address_bits} address bits has "
                f"{address_bits + (1 << address_bits)} inputs, not {self.n}"
            )
        while len(self.mask) < 2 * self.p.N + 64:
            self.grow()
        p = self.p
        ip = np.array(
            [
                p.N,
                p.theta_GA,
                p.theta_del,
                p.theta_sub,
                self.theta_mna,
                int(p.do_GA_subsumption),
                int(p.do_action_set_subsumption),
                self.FAST.CROSS_UNIFORM if p.crossover == "uniform" else self.FAST.CROSS_TWO_POINT,
                self.FAST.SELECT_TOURNAMENT if p.selection == "tournament" else self.FAST.SELECT_ROULETTE,
            ],
            dtype=np.int64,
        )
        fp = np.array(
            [p.beta, p.alpha, p.epsilon_0, p.nu, p.chi, p.mu, p.delta, p.P_hash, p.p_I, p.epsilon_I, p.F_I, p.tau]
        )
        st = np.array([self.size, self.t, self.dead, self.numerosity], dtype=np.int64)
        out = np.zeros(problems, dtype=np.int8)
        self.FAST.run_mux(
            problems, self.n, address_bits, float(reward), self.k, self.mask, self.value, self.action, self.pred,
            self.err, self.fit, self.num, self.asz, self.exp, self.ts, st, ip, fp, self._rs, out,
        )  # fmt: skip
        self.size, self.t, self.dead = int(st[0]), int(st[1]), int(st[2])
        self.stale = True
        return out

    def situation(self, observation: npt.ArrayLike) -> int:
        """An observation (0/1 array) as the integer situation."""
        return self._encode(observation)

    def act(
        self, sigma: int, explore: bool, p_explr: float = 1.0, want_prediction: bool = True
    ) -> tuple[int, I64, npt.NDArray[np.float64]]:
        """Match, predict and choose: the action, the action set and the prediction array.

        A pure-exploration step (``explore`` with ``p_explr`` 1) that does not ask for the
        prediction array skips it: the action is drawn among those present (all, after covering).
        """
        m = self.generate_match_set(sigma)
        if explore and p_explr >= 1.0 and not want_prediction:
            present = np.flatnonzero(np.bincount(self.action[m], minlength=self.k))
            self.rng.random()  # the draw select_action makes against p_explr: the random stream stays the same
            a = int(present[int(self.rng.integers(len(present)))])
            return a, m[self.action[m] == a], np.full(self.k, np.nan)
        pa = self.generate_prediction_array(m)
        a = self.select_action(pa, explore, p_explr)
        return a, m[self.action[m] == a], pa

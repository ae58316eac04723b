"""The population [P] of XCS as parallel numpy arrays: add, remove, compact, index, insert, delete.

A macroclassifier ``i`` is row ``i`` of the arrays (``mask``, ``value``, ``action``, ``pred``,
``err``, ``fit``, ``num``, ``asz``, ``exp``, ``ts``); the first ``size`` rows are in use. A
removed macroclassifier is marked dead (numerosity 0) and dropped by :meth:`ClassifierSet.compact`
between problems, so that indices held during a step stay valid. An index maps ``(mask, value,
action)`` to the live row, for INSERT IN POPULATION; it goes ``stale`` when compiled code wrote the
arrays and is rebuilt when next needed. :class:`~mrcps.xcs.system.XCS` is a classifier set.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from mrcps.xcs.params import XCSParams

__all__ = ["I64", "ClassifierSet"]

_KERNELS: Any
try:  # the compiled roulette wheel of the deletion, and the update (the ``fast`` extra)
    from mrcps.xcs import _kernels as _KERNELS
except ImportError:  # pragma: no cover - numpy path
    _KERNELS = None

#: an array of macroclassifier indices
I64 = npt.NDArray[np.int64]


class ClassifierSet:
    """The population's arrays, room for ``capacity`` macroclassifiers to start with (they grow).

    Args:
        capacity: rows allocated at first.
    """

    #: the compiled helpers (deletion, update), or ``None`` without numba (the ``fast`` extra)
    KERNELS: ClassVar[Any] = _KERNELS
    #: the parameters (``N``, ``theta_del``, ``delta``) and the generator, set by the learner
    p: XCSParams
    rng: np.random.Generator
    #: the time (explore problems so far): a new classifier's time stamp
    t: int

    def __init__(self, capacity: int) -> None:
        cap = capacity  # rows: a macroclassifier per row, the first ``size`` in use
        self.mask = np.zeros(cap, dtype=np.uint64)
        self.value = np.zeros(cap, dtype=np.uint64)
        self.action = np.zeros(cap, dtype=np.int64)
        self.pred = np.zeros(cap)
        self.err = np.zeros(cap)
        self.fit = np.zeros(cap)
        self.num = np.zeros(cap, dtype=np.int64)
        self.asz = np.zeros(cap)
        self.exp = np.zeros(cap, dtype=np.int64)
        self.ts = np.zeros(cap, dtype=np.int64)
        self.size = 0
        #: dead rows (numerosity 0) not dropped yet by :meth:`compact`
        self.dead = 0
        self._index: dict[tuple[int, int, int], int] = {}  # (mask, value, action) -> live macroclassifier
        #: whether the index is out of date (compiled problems wrote the arrays): rebuilt when next needed
        self.stale = False

    @property
    def numerosity(self) -> int:
        """The number of microclassifiers."""
        return int(self.num[: self.size].sum())

    def grow(self) -> None:
        """Double the arrays' capacity (the live entries stay where they are)."""
        for name in ("mask", "value", "action", "pred", "err", "fit", "num", "asz", "exp", "ts"):
            a = getattr(self, name)
            setattr(self, name, np.concatenate([a, np.zeros_like(a)]))

    def add(self, mask: int, value: int, action: int, pred: float, err: float, fit: float) -> int:
        """Append a new macroclassifier of numerosity 1 (no check for an identical one): its index."""
        if self.size == len(self.mask):
            self.grow()
        i = self.size
        self.mask[i], self.value[i], self.action[i] = mask, value, action
        self.pred[i], self.err[i], self.fit[i] = pred, err, fit
        self.num[i], self.asz[i], self.exp[i], self.ts[i] = 1, 1.0, 0, self.t
        if not self.stale:
            self._index[(mask, value, action)] = i
        self.size += 1
        return i

    def remove(self, i: int) -> None:
        """Mark a macroclassifier dead (numerosity 0); :meth:`compact` drops it between problems,
        so that indices held during a step (the action set) stay valid."""
        self.num[i] = 0
        self.fit[i] = 0.0
        self.asz[i] = 0.0
        self.dead += 1
        if not self.stale:
            self._index.pop((int(self.mask[i]), int(self.value[i]), int(self.action[i])), None)

    def compact(self, force: bool = False) -> None:
        """Drop the dead entries (in batches of 32, or every one with ``force``) and rebuild the index."""
        if self.dead < (1 if force else 32):  # dead entries are filtered where they matter: drop them in batches
            return
        self.dead = 0
        s = self.size
        live = np.flatnonzero(self.num[:s] > 0)
        if len(live) == s:
            return
        for name in ("mask", "value", "action", "pred", "err", "fit", "num", "asz", "exp", "ts"):
            a = getattr(self, name)
            a[: len(live)] = a[live]
        self.size = len(live)
        self.reindex()

    def reindex(self) -> None:
        """Rebuild the index of live macroclassifiers from the arrays (after they were written directly)."""
        self.stale = False
        s = self.size
        self._index = {
            (int(m), int(v), int(a)): i
            for i, (m, v, a, n) in enumerate(
                zip(
                    self.mask[:s].tolist(),
                    self.value[:s].tolist(),
                    self.action[:s].tolist(),
                    self.num[:s].tolist(),
                    strict=True,
                )
            )
            if n > 0
        }

    def insert_in_population(self, mask: int, value: int, action: int, pred: float, err: float, fit: float) -> None:
        """Add a classifier, or raise the numerosity of an identical one."""
        if self.stale:
            self.reindex()
        i = self._index.get((mask, value, action))
        if i is not None:
            self.num[i] += 1
        else:
            self.add(mask, value, action, pred, err, fit)

    def delete_from_population(self) -> None:
        """While the population exceeds N microclassifiers, delete by deletion vote (roulette)."""
        while True:
            s = self.size
            num = self.num[:s]
            total = int(num.sum())
            if total <= self.p.N:
                return
            if self.KERNELS is not None:
                i = int(
                    self.KERNELS.deletion_index(
                        self.asz, self.num, self.fit, self.exp, s, self.p.theta_del, self.p.delta, self.rng.random()
                    )
                )
                if self.num[i] > 1:
                    self.num[i] -= 1
                else:
                    self.remove(i)
                continue
            fit = self.fit[:s]
            av_fitness = float(np.cumsum(fit)[-1]) / total  # a sequential sum, as the compiled path adds
            vote = self.asz[:s] * num
            with np.errstate(divide="ignore", invalid="ignore"):
                per = fit / num  # NaN for dead entries, whose vote is 0 anyway
                low = (self.exp[:s] > self.p.theta_del) & (per < self.p.delta * av_fitness)
                if low.any():
                    vote[low] *= av_fitness / per[low]
            cum = np.cumsum(vote)
            i = int(min(np.searchsorted(cum, self.rng.random() * cum[-1], side="right"), s - 1))
            if self.num[i] > 1:
                self.num[i] -= 1
            else:
                self.remove(i)

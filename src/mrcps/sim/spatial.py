"""A uniform grid over the arena: which points lie near which (the world's spatial index).

Every neighbourhood question the world asks — what a camera can see, which robot a rat
flees, which rats a robot catches, which robots collide, where a respawned rat may land —
is "which points of set P lie within distance R of the points of set Q". A
:class:`Grid` buckets P into square cells of side ``cell`` (one stable counting sort), and
:meth:`Grid.within` gathers, for every query point at once, the points of the
``(2k + 1)²`` cells around it (``k = ceil(R / cell)``) and keeps those within R: a query
costs O(|Q| + candidates), never |P| · |Q|, and there is no Python loop over points.

Why a grid of our own and not ``scipy.spatial.cKDTree``: the world's points are spread
evenly over a known rectangle (the arena), they move every step so the index is rebuilt
every step (for a grid that is one counting sort of small integer keys), the query radii are
fixed by the configuration, and a grid keeps the core dependencies at numpy and python-sat.
:func:`within_reference` is the brute-force reference the tests compare it with.

Examples:
    >>> import numpy as np
    >>> g = Grid(np.array([1.0, 5.0, 9.0]), np.array([1.0, 1.0, 1.0]), cell=2.0, width=10.0, height=10.0)
    >>> qi, pi, d2 = g.within(np.array([4.0]), np.array([1.0]), 1.5)
    >>> pi.tolist(), d2.tolist()
    ([1], [1.0])
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["Grid", "within_reference"]

#: the most cells a grid uses (keys then fit in int16, which numpy sorts by radix): how the index
#: works, not a size a user can ask for, so it is not one of mrcps.limits
MAX_CELLS = 32767
#: up to this many (query, point) pairs, every pair is a candidate: cheaper than the index
SMALL = 4096


class Grid:
    """Points ``(x, y)`` bucketed into square cells of at least ``cell`` over a ``width × height`` arena.

    Points outside the arena go to the nearest border cell, which keeps queries exact.
    The cell grows when the arena would need more than ``max(256, 4·len(x))`` cells. A query
    with at most ``small`` (query, point) pairs in all tests every pair instead.
    """

    def __init__(
        self, x: np.ndarray, y: np.ndarray, cell: float, width: float, height: float, *, small: int = SMALL
    ) -> None:
        n = len(x)
        self.small = small
        budget = min(MAX_CELLS, max(256, 4 * n))
        # a hair over the asked size, so that a query of exactly that radius needs one ring of cells
        cell = max(float(cell) * (1 + 1e-9), math.sqrt(width * height / budget), 1e-9)
        nx, ny = max(1, math.ceil(width / cell)), max(1, math.ceil(height / cell))
        while nx * ny > MAX_CELLS:
            cell *= 1.25
            nx, ny = max(1, math.ceil(width / cell)), max(1, math.ceil(height / cell))
        self.cell, self.nx, self.ny = cell, nx, ny
        self.x, self.y = x, y
        self._index: tuple[np.ndarray, np.ndarray] | None = None

    def _built(self) -> tuple[np.ndarray, np.ndarray]:
        """``(order, start)``: the points sorted by cell, and where each cell's points start (built once)."""
        if self._index is None:
            key = (self._cy(self.y) * self.nx + self._cx(self.x)).astype(np.int16)
            start = np.zeros(self.nx * self.ny + 1, dtype=np.int64)
            np.cumsum(np.bincount(key, minlength=self.nx * self.ny), out=start[1:])
            self._index = (np.argsort(key, kind="stable"), start)
        return self._index

    def _cx(self, x: np.ndarray) -> np.ndarray:
        cells: np.ndarray = np.minimum(np.maximum(x / self.cell, 0.0), self.nx - 1).astype(np.int64)
        return cells

    def _cy(self, y: np.ndarray) -> np.ndarray:
        cells: np.ndarray = np.minimum(np.maximum(y / self.cell, 0.0), self.ny - 1).astype(np.int64)
        return cells

    def candidates(self, qx: np.ndarray, qy: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """Every (query, point) pair whose cells are near enough: ``(qi, pi)``, a superset of :meth:`within`.

        Few pairs in all (at most :data:`SMALL`): every pair, without building the index.
        """
        nq, n = len(qx), len(self.x)
        if nq * n <= self.small:
            qi, pi = np.divmod(np.arange(nq * n), n)
            return qi, pi
        order, start = self._built()
        k = max(0, math.ceil(radius / self.cell))
        offs = np.arange(-k, k + 1)
        cx = self._cx(qx)[:, None] + offs[None, :]
        cy = self._cy(qy)[:, None] + offs[None, :]
        okx, oky = (cx >= 0) & (cx < self.nx), (cy >= 0) & (cy < self.ny)
        np.minimum(np.maximum(cx, 0, out=cx), self.nx - 1, out=cx)
        np.minimum(np.maximum(cy, 0, out=cy), self.ny - 1, out=cy)
        cell = ((cy * self.nx)[:, :, None] + cx[:, None, :]).reshape(-1)
        ok = (oky[:, :, None] & okx[:, None, :]).reshape(-1)
        lo = start[cell]
        counts = start[cell + 1] - lo
        counts[~ok] = 0
        per_query = counts.reshape(nq, (2 * k + 1) ** 2).sum(axis=1)
        qi = np.repeat(np.arange(nq), per_query)
        nz = np.flatnonzero(counts)
        counts, lo = counts[nz], lo[nz]
        first = np.cumsum(counts) - counts
        pos = np.arange(len(qi)) + np.repeat(lo - first, counts)
        return qi, order[pos]

    def within(
        self, qx: np.ndarray, qy: np.ndarray, radius: float, *, strict: bool = False
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pairs (query ``qi``, point ``pi``) at squared distance ``d2 <= radius²`` (``<`` if ``strict``).

        Pairs come grouped by query, in query order.
        """
        qi, pi = self.candidates(qx, qy, radius)
        dx, dy = self.x[pi] - qx[qi], self.y[pi] - qy[qi]
        d2 = dx * dx + dy * dy
        keep = d2 < radius * radius if strict else d2 <= radius * radius
        return qi[keep], pi[keep], d2[keep]


def within_reference(
    px: np.ndarray, py: np.ndarray, qx: np.ndarray, qy: np.ndarray, radius: float, *, strict: bool = False
) -> set[tuple[int, int]]:
    """Every (query, point) pair within ``radius``, comparing all pairs (the reference for :class:`Grid`)."""
    out = set()
    for i in range(len(qx)):
        for j in range(len(px)):
            dx, dy = float(px[j] - qx[i]), float(py[j] - qy[i])
            d2 = dx * dx + dy * dy
            if (d2 < radius * radius) if strict else (d2 <= radius * radius):
                out.add((i, j))
    return out

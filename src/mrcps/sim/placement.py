"""Where a world starts: occupants scattered, each robot in a quadrant of its own clear of Clyde, facing the centre.

The seeded placement :class:`~mrcps.sim.motion.Physics` makes its bodies with, drawn from the
world's generator in a fixed order (occupants, robots, headings), so a seed gives one start.
"""

from __future__ import annotations

import numpy as np

from mrcps.sim.spatial import Grid
from mrcps.sim.world import KINDS, Occupants, WorldConfig

__all__ = ["ELEPHANT_CLEARANCE", "REDRAWS", "ROUNDS", "START_JITTER", "face_centre", "place_occupants", "place_robots"]

#: robots start at least this far from every elephant
ELEPHANT_CLEARANCE = 15.0
#: rejection-sampling rounds before a point is taken anyway
ROUNDS = 1000
#: and redraws in all, so that a world crowded with elephants (no clear place left) starts in bounded time
REDRAWS = 100_000
#: a robot starts facing the arena's centre, give or take up to this many degrees (seeded)
START_JITTER = 15.0


def place_occupants(cfg: WorldConfig, rng: np.random.Generator) -> Occupants:
    """The world's occupants at seeded random points and headings (elephants first, then humans, ducks, rats)."""
    counts = {"human": cfg.humans, "duck": cfg.ducks, "rat": cfg.rats, "elephant": cfg.n_elephants}
    kinds = np.concatenate(
        [np.full(counts[k], KINDS.index(k), dtype=np.int8) for k in ("elephant", "human", "duck", "rat")]
    )
    n, r = len(kinds), 4.0
    x = rng.uniform(r, cfg.width - r, n)
    y = rng.uniform(r, cfg.height - r, n)
    return Occupants(kinds, x, y, rng.uniform(0, 360, n))


def place_robots(
    cfg: WorldConfig, rng: np.random.Generator, n: int, occupants: Occupants, elephants: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` robots' positions ``(x, y)``: each in a quadrant of its own (while there are enough), at least
    :data:`ELEPHANT_CLEARANCE` from the ``elephants`` (occupant ids) when a clear place is found in time."""
    r = cfg.robot_radius
    gx, gy = cfg.grid
    qw, qh = cfg.width / gx, cfg.height / gy
    distinct = min(n, cfg.quadrants)
    quads = rng.choice(cfg.quadrants, size=distinct, replace=False)
    col, row = quads % gx, quads // gx
    x0, x1 = _span(col * qw, (col + 1) * qw, r, cfg.width)
    y0, y1 = _span(row * qh, (row + 1) * qh, r, cfg.height)
    rest = n - distinct
    x0 = np.concatenate([x0, np.full(rest, r)])
    x1 = np.concatenate([x1, np.full(rest, cfg.width - r)])
    y0 = np.concatenate([y0, np.full(rest, r)])
    y1 = np.concatenate([y1, np.full(rest, cfg.height - r)])
    x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
    if len(elephants):
        ex, ey = occupants.x[elephants], occupants.y[elephants]
        grid = Grid(ex, ey, ELEPHANT_CLEARANCE, cfg.width, cfg.height)  # the elephants stay put: built once
        todo = np.arange(n)  # only a robot redrawn can be too close now (the same draws as testing all)
        spent = 0
        for _ in range(ROUNDS):
            qi, _pi, _d2 = grid.within(x[todo], y[todo], ELEPHANT_CLEARANCE, strict=True)
            bad = todo[np.unique(qi)]
            spent += len(bad)
            if not len(bad) or spent > REDRAWS:
                break
            x[bad], y[bad] = rng.uniform(x0[bad], x1[bad]), rng.uniform(y0[bad], y1[bad])
            todo = bad
    return x, y


def face_centre(cfg: WorldConfig, rng: np.random.Generator, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Headings toward the arena's centre, each turned by a seeded jitter of up to :data:`START_JITTER`°.

    A robot looking at the centre has the most of the arena in its vision cone, so the
    camera sees occupants and the program acts from its first steps; a robot exactly at
    the centre faces a seeded random direction.
    """
    cx, cy = cfg.width / 2, cfg.height / 2
    jitter = rng.uniform(-START_JITTER, START_JITTER, len(x))
    centre = np.degrees(np.arctan2(cy - y, cx - x))
    at_centre = (x == cx) & (y == cy)
    if at_centre.any():
        centre[at_centre] = rng.uniform(0.0, 360.0, int(at_centre.sum()))
    heading: np.ndarray = (centre + jitter) % 360.0
    return heading


def _span(lo: np.ndarray, hi: np.ndarray, r: float, limit: float) -> tuple[np.ndarray, np.ndarray]:
    """Where a disc's centre may go to lie inside [lo, hi] (with a hair to spare), or the middle."""
    eps = 1e-9 * limit
    a, b = np.maximum(lo + r + eps, r), np.minimum(hi - r - eps, limit - r)
    mid = np.clip((lo + hi) / 2, r, limit - r)
    return np.where(a <= b, a, mid), np.where(a <= b, b, mid)

"""The arena's occupants and the robots' bodies, in arrays (paper §IV), with a view of one entry each.

Occupants are humans, ducks, rats and elephants (Clyde), each with the paper's features size and
legs (:data:`FEATURES`). Positions live in numpy arrays (:class:`Occupants`, :class:`Bodies`);
:class:`Occupant` and :class:`Body` are views of one entry, for code that wants one object at a
time. Every change bumps the arrays' ``version``, which the spatial indexes use to know they are
stale. :mod:`mrcps.sim.world` re-exports every name.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import ClassVar

import numpy as np

__all__ = [
    "FEATURES",
    "KINDS",
    "KIND_FEATURES",
    "KIND_RADIUS",
    "RADIUS",
    "Bodies",
    "Body",
    "Occupant",
    "Occupants",
]

#: kind → (size bit, legs bit): size 0 large / 1 small, legs 0 two / 1 four (paper §IV)
FEATURES = {"human": (0, 0), "duck": (1, 0), "rat": (1, 1), "elephant": (0, 1)}
RADIUS = {"human": 1.5, "duck": 0.8, "rat": 0.6, "elephant": 4.0}
#: occupant kinds in code order (an occupant's ``kind`` array holds the index)
KINDS = ("human", "duck", "rat", "elephant")
HUMAN, DUCK, RAT, ELEPHANT = range(4)
#: per kind code: radius, and the three-bit camera feature code without the range bit
KIND_RADIUS = np.array([RADIUS[k] for k in KINDS])
KIND_FEATURES = np.array([FEATURES[k][0] * 4 + FEATURES[k][1] * 2 for k in KINDS], dtype=np.int64)


class Occupants:
    """Every occupant's kind, position and heading, in arrays indexed by occupant id.

    Args:
        kinds: kind codes (indices into :data:`KINDS`).
        x: positions and headings.
        y: likewise.
        heading: likewise.
    """

    #: derived from the arrays (the per-occupant views), not state of their own
    _CACHES: ClassVar[tuple[str, ...]] = ("_views",)

    def __init__(self, kinds: np.ndarray, x: np.ndarray, y: np.ndarray, heading: np.ndarray) -> None:
        self.kind = np.asarray(kinds, dtype=np.int8)
        self.x = np.asarray(x, dtype=np.float64)
        self.y = np.asarray(y, dtype=np.float64)
        self.heading = np.asarray(heading, dtype=np.float64)
        self.radius = KIND_RADIUS[self.kind]
        self.version = 0
        self._views = [Occupant(self, i) for i in range(len(self.kind))]

    @classmethod
    def from_list(cls, rows: Sequence[tuple[str, float, float, float]]) -> Occupants:
        """From ``(kind, x, y, heading)`` rows (ids are the row numbers)."""
        return cls(
            np.array([KINDS.index(k) for k, *_ in rows], dtype=np.int8),
            np.array([r[1] for r in rows], dtype=np.float64),
            np.array([r[2] for r in rows], dtype=np.float64),
            np.array([r[3] for r in rows], dtype=np.float64),
        )

    def touch(self) -> None:
        """Mark the positions changed."""
        self.version += 1

    def __len__(self) -> int:
        return len(self.kind)

    def __getitem__(self, i: int) -> Occupant:
        return self._views[i]

    def __iter__(self) -> Iterator[Occupant]:
        return iter(self._views)


class Occupant:
    """A view of one occupant (a human, duck, rat or elephant) in :class:`Occupants`."""

    __slots__ = ("group", "id")

    def __init__(self, group: Occupants, index: int) -> None:
        self.group = group
        self.id = index

    def __repr__(self) -> str:
        return f"Occupant({self.id}, {self.kind!r}, {self.x:.3f}, {self.y:.3f})"

    @property
    def kind(self) -> str:
        """``human``, ``duck``, ``rat`` or ``elephant``."""
        return KINDS[int(self.group.kind[self.id])]

    @property
    def x(self) -> float:
        """Position."""
        return float(self.group.x[self.id])

    @x.setter
    def x(self, value: float) -> None:
        self.group.x[self.id] = value
        self.group.touch()

    @property
    def y(self) -> float:
        """Position."""
        return float(self.group.y[self.id])

    @y.setter
    def y(self, value: float) -> None:
        self.group.y[self.id] = value
        self.group.touch()

    @property
    def heading(self) -> float:
        """Direction of travel, degrees."""
        return float(self.group.heading[self.id])

    @property
    def radius(self) -> float:
        """Body radius."""
        return RADIUS[self.kind]

    @property
    def size_bit(self) -> int:
        """0 large, 1 small."""
        return FEATURES[self.kind][0]

    @property
    def legs_bit(self) -> int:
        """0 two legs, 1 four legs."""
        return FEATURES[self.kind][1]

    @property
    def small(self) -> bool:
        """Whether an arm can grasp it."""
        return self.size_bit == 1


class Bodies:
    """Every robot's body: positions in arrays (robot ``j`` at index ``j - 1``), one radius, trails.

    A trail is kept as one ``(n, 2)`` snapshot of all positions per recorded step.
    """

    #: the per-robot views, and the trails (pictures, kept only with ``trails``: not part of a checkpoint)
    _CACHES: ClassVar[tuple[str, ...]] = ("_views", "snapshots")

    def __init__(self, x: np.ndarray, y: np.ndarray, radius: float) -> None:
        self.x = np.asarray(x, dtype=np.float64)
        self.y = np.asarray(y, dtype=np.float64)
        self.radius = float(radius)
        self.version = 0
        self.snapshots: list[np.ndarray] = []
        self._views = [Body(self, j) for j in range(1, len(self.x) + 1)]

    def touch(self) -> None:
        """Mark the positions changed."""
        self.version += 1

    def record(self) -> None:
        """Append every robot's position to the trails."""
        self.snapshots.append(np.stack([self.x, self.y], axis=1))

    def __len__(self) -> int:
        return len(self.x)

    def __getitem__(self, i: int) -> Body:
        return self._views[i]

    def __iter__(self) -> Iterator[Body]:
        return iter(self._views)


class Body:
    """A view of robot ``index``'s body in :class:`Bodies`."""

    __slots__ = ("group", "index")

    def __init__(self, group: Bodies, index: int) -> None:
        self.group = group
        self.index = index

    @property
    def x(self) -> float:
        """Position."""
        return float(self.group.x[self.index - 1])

    @x.setter
    def x(self, value: float) -> None:
        self.group.x[self.index - 1] = value
        self.group.touch()

    @property
    def y(self) -> float:
        """Position."""
        return float(self.group.y[self.index - 1])

    @y.setter
    def y(self, value: float) -> None:
        self.group.y[self.index - 1] = value
        self.group.touch()

    @property
    def radius(self) -> float:
        """Body radius."""
        return self.group.radius

    @property
    def trail(self) -> list[tuple[float, float]]:
        """Every recorded position, oldest first."""
        i = self.index - 1
        return [(float(s[i, 0]), float(s[i, 1])) for s in self.group.snapshots]

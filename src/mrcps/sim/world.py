"""A seeded 2-D arena with the paper's occupants and the robots' bodies (paper §IV).

The arena is a ``width × height`` rectangle divided into a ``grid`` of quadrants
(numbered row by row from the bottom left). Occupants are humans, ducks, rats and one
elephant (Clyde), each with the paper's features size and legs; they move by simple
seeded behaviours: rats flee a nearby robot, Clyde wanders, ducks and humans stroll.
Robots have a body (position, radius), a vision vector (heading, cone half-angle,
range), a motion vector that follows their state model, a normal and a fast speed, and
an arm with a reach. Walls stop a robot.

Angles are degrees, counter-clockwise from the +x axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mrcps.errors import ConfigError

__all__ = ["FEATURES", "Body", "Occupant", "WorldConfig", "angle_diff", "bearing"]

#: kind → (size bit, legs bit): size 0 large / 1 small, legs 0 two / 1 four (paper §IV)
FEATURES = {"human": (0, 0), "duck": (1, 0), "rat": (1, 1), "elephant": (0, 1)}
RADIUS = {"human": 1.5, "duck": 0.8, "rat": 0.6, "elephant": 4.0}


def bearing(x0: float, y0: float, x1: float, y1: float) -> float:
    """Direction from (x0, y0) to (x1, y1), degrees in [0, 360)."""
    return math.degrees(math.atan2(y1 - y0, x1 - x0)) % 360.0


def angle_diff(a: float, b: float) -> float:
    """Smallest absolute difference of two angles, degrees in [0, 180]."""
    d = abs(a - b) % 360.0
    return min(d, 360.0 - d)


@dataclass
class WorldConfig:
    """Everything that shapes a world; every field has a documented default.

    Raises:
        ConfigError: from :meth:`check`, for values out of range.
    """

    width: float = 100.0
    height: float = 100.0
    grid: tuple[int, int] = (2, 2)
    humans: int = 6
    ducks: int = 6
    rats: int = 8
    elephant: bool = True
    close_distance: float = 20.0
    max_camera_messages: int = 3
    motion_detector: bool = True
    locks: bool = False
    stroll_speed: float = 0.4
    rat_speed: float = 0.6
    rat_flee_speed: float = 1.6
    rat_flee_distance: float = 12.0
    elephant_speed: float = 0.5
    turn_sigma: float = 25.0
    robot_radius: float = 2.0
    robot_speed: float = 1.0
    robot_fast_speed: float = 3.0
    reach: float = 2.0
    cone_half_angle: float = 45.0
    vision_range: float = 50.0
    align_tolerance: float = 5.0
    lock_grace: int = 8

    def check(self) -> WorldConfig:
        """Validate and return ``self``."""
        if self.width <= 0 or self.height <= 0:
            raise ConfigError("world.width and world.height must be > 0")
        gx, gy = self.grid
        if gx < 1 or gy < 1:
            raise ConfigError(f"world.grid must be two integers >= 1, got {list(self.grid)}")
        for name in ("humans", "ducks", "rats", "max_camera_messages", "lock_grace"):
            if getattr(self, name) < 0:
                raise ConfigError(f"world.{name} must be >= 0")
        for name in ("close_distance", "robot_radius", "robot_speed", "robot_fast_speed", "vision_range", "reach"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"world.{name} must be > 0")
        if not 0 < self.cone_half_angle <= 180:
            raise ConfigError("world.cone_half_angle must be in (0, 180]")
        return self

    @property
    def quadrants(self) -> int:
        """Number of quadrants."""
        return self.grid[0] * self.grid[1]

    def quadrant_of(self, x: float, y: float) -> int:
        """The quadrant containing a point."""
        gx, gy = self.grid
        col = min(gx - 1, max(0, int(x / self.width * gx)))
        row = min(gy - 1, max(0, int(y / self.height * gy)))
        return row * gx + col

    def quadrants_overlapped(self, x: float, y: float, r: float) -> frozenset[int]:
        """The quadrants a disc of radius ``r`` at (x, y) overlaps (closed rectangles, open disc)."""
        gx, gy = self.grid
        qw, qh = self.width / gx, self.height / gy
        out = set()
        for row in range(gy):
            for col in range(gx):
                nx = min(max(x, col * qw), (col + 1) * qw)
                ny = min(max(y, row * qh), (row + 1) * qh)
                if (nx - x) ** 2 + (ny - y) ** 2 < r * r or (nx == x and ny == y):
                    out.add(row * gx + col)
        return frozenset(out)


@dataclass
class Occupant:
    """A human, duck, rat or elephant."""

    id: int
    kind: str
    x: float
    y: float
    heading: float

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


@dataclass
class Body:
    """A robot's body in the world."""

    index: int
    x: float
    y: float
    radius: float
    trail: list[tuple[float, float]] = field(default_factory=list)


def wander(o: Occupant, speed: float, sigma: float, rng: np.random.Generator, cfg: WorldConfig) -> None:
    """Turn a little at random, step forward, bounce off the walls."""
    o.heading = (o.heading + float(rng.normal(0.0, sigma))) % 360.0
    step(o, speed, cfg)


def step(o: Occupant, speed: float, cfg: WorldConfig) -> None:
    """Move along the heading; reflect the heading at a wall."""
    rad = math.radians(o.heading)
    nx, ny = o.x + speed * math.cos(rad), o.y + speed * math.sin(rad)
    r = o.radius
    if not r <= nx <= cfg.width - r:
        o.heading = (180.0 - o.heading) % 360.0
        nx = min(max(nx, r), cfg.width - r)
    if not r <= ny <= cfg.height - r:
        o.heading = (-o.heading) % 360.0
        ny = min(max(ny, r), cfg.height - r)
    o.x, o.y = nx, ny

"""The television camera's image processor and the shared motion detector (paper §III–IV).

Each step, per robot, the occupants in its vision cone become external messages in that
robot's external segment with the paper's coding, nearest first, up to a configurable
number: size (0 large, 1 small), legs (0 two, 1 four), range (0 close, 1 far, by the
configurable close distance). A payload wider than three bits is padded with 0s.

All robots' cameras are processed at once (:func:`look`): the occupants near each robot
come from the occupants' :class:`~mrcps.sim.spatial.Grid`, the cone and range test runs
on those pairs (:func:`cone_filter`), one sort orders every robot's sightings nearest
first, and the messages are built with integer arithmetic. :func:`in_cone` is the
brute-force reference for one robot (every occupant tested), with the same geometry.

**SCAN** ("vision vector performs 360 scan", Table 1; legal only when halted): in the step after
a robot's SCAN is applied its image processor reports the nearest objects *all around* it,
within the vision range and nearest first, up to the same per-step limit, instead of its cone.
The sweep turns the camera through a full circle, so the vision vector ends where it started
(and with it, while coupled, the course).

The motion detector ("a motion detection device which could identify all robot's that
were in motion") posts, each step, one global message per moving robot, addressed to it,
whose content is type ``00`` and the robot's quadrant (:func:`motion_messages`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mrcps.mrc.tags import TagLayout
from mrcps.sim.locks import MOTION, SupervisorCodec
from mrcps.sim.spatial import Grid
from mrcps.sim.world import DUCK, KIND_FEATURES, RAT, Bodies, Occupant, Occupants, WorldConfig

__all__ = [
    "CameraImage",
    "Sighting",
    "camera_payload",
    "cone_filter",
    "decode_image",
    "graspable_in",
    "in_cone",
    "look",
    "motion_messages",
]


@dataclass(frozen=True)
class Sighting:
    """An occupant in a robot's vision cone."""

    occupant: Occupant
    distance: float
    bearing: float


def cone_filter(
    dx: np.ndarray, dy: np.ndarray, heading: np.ndarray, cfg: WorldConfig, half_angle: float | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Which offsets ``(dx, dy)`` from a robot lie in its vision cone: ``(kept, distance, bearing)``.

    In the cone means within ``vision_range`` and within ``cone_half_angle`` of the heading
    (an occupant exactly at the robot's centre is always seen). ``kept`` indexes the offsets
    in the cone; ``distance`` and ``bearing`` are theirs. ``half_angle`` overrides the cone's
    (180: all around, a SCAN).
    """
    d2 = dx * dx + dy * dy
    near = np.flatnonzero(d2 <= cfg.vision_range * cfg.vision_range)
    dx, dy, heading = dx[near], dy[near], heading[near]
    d = np.sqrt(d2[near])
    b = np.degrees(np.arctan2(dy, dx)) % 360.0
    diff = np.abs(b - heading) % 360.0
    diff = np.minimum(diff, 360.0 - diff)
    half = cfg.cone_half_angle if half_angle is None else half_angle
    keep = (d <= cfg.vision_range) & ((diff <= half) | (d == 0))
    return near[keep], d[keep], b[keep]


def in_cone(x: float, y: float, heading: float, occupants: Occupants, cfg: WorldConfig) -> list[Sighting]:
    """The occupants in the vision cone of a robot at (x, y), nearest first (every occupant tested)."""
    dx, dy = occupants.x - x, occupants.y - y
    ids, d, b = cone_filter(dx, dy, np.full(len(dx), float(heading)), cfg)
    order = np.lexsort((ids, d))
    return [Sighting(occupants[int(ids[k])], float(d[k]), float(b[k])) for k in order]


def camera_payload(s: Sighting, cfg: WorldConfig) -> str:
    """The paper's three feature bits: size, legs, range."""
    far = 0 if s.distance <= cfg.close_distance else 1
    return f"{s.occupant.size_bit}{s.occupant.legs_bit}{far}"


def decode_image(payload: str) -> dict[str, object]:
    """What an image message says, in words (IMAGE R)."""
    size, legs, far = payload[0], payload[1], payload[2]
    kind = {("0", "0"): "human", ("1", "0"): "duck", ("1", "1"): "rat", ("0", "1"): "elephant"}[(size, legs)]
    return {
        "object": kind,
        "size": "small" if size == "1" else "large",
        "legs": 4 if legs == "1" else 2,
        "range": "far" if far == "1" else "close",
    }


class CameraImage:
    """Every robot's sightings at one moment, nearest first, in arrays grouped by robot.

    Robot ``j``'s sightings are ``occupant[start[j-1]:start[j]]`` (and the same slices of
    ``distance`` and ``bearing``); ``heading`` holds each robot's heading when it looked.
    """

    def __init__(
        self, occupants: Occupants, robot: np.ndarray, occupant: np.ndarray, distance: np.ndarray,
        bearing: np.ndarray, heading: np.ndarray, n: int, versions: tuple[int, int], full: bool = True,
    ) -> None:  # fmt: skip
        self.occupants = occupants
        self.robot, self.occupant, self.distance, self.bearing = robot, occupant, distance, bearing
        self.heading = heading
        self.versions = versions
        #: every robot looked (``heading[j - 1]`` is robot ``j``'s); else ``heading`` is per robot asked
        self.full = full
        self.start = np.searchsorted(robot, np.arange(1, n + 2))
        self._headings: list[float] | None = None
        self._nearest: list[float | None] | None = None

    def heading_of(self, j: int) -> float:
        """Robot ``j``'s heading when it looked."""
        if self._headings is None:
            self._headings = self.heading.tolist()
        return self._headings[j - 1]

    def sightings(self, j: int) -> list[Sighting]:
        """Robot ``j``'s sightings."""
        a, b = int(self.start[j - 1]), int(self.start[j])
        occ, d, br = self.occupant[a:b].tolist(), self.distance[a:b].tolist(), self.bearing[a:b].tolist()
        return [Sighting(self.occupants[o], dd, bb) for o, dd, bb in zip(occ, d, br, strict=True)]

    def nearest_bearing(self, j: int) -> float | None:
        """Bearing of robot ``j``'s nearest sighting, or ``None``."""
        if not self.full:  # one robot's view: no table for all robots
            a = int(self.start[j - 1])
            return float(self.bearing[a]) if a < int(self.start[j]) else None
        if self._nearest is None:
            first, has = self.start[:-1], self.start[:-1] < self.start[1:]
            b = self.bearing[np.minimum(first, max(0, len(self.bearing) - 1))] if len(self.bearing) else first * 0.0
            self._nearest = [float(v) if h else None for v, h in zip(b.tolist(), has.tolist(), strict=True)]
        return self._nearest[j - 1]

    def messages(self, layout: TagLayout, cfg: WorldConfig) -> tuple[np.ndarray, np.ndarray]:
        """The camera messages, up to ``max_camera_messages`` per robot: ``(robots, values)`` (ints)."""
        rank = np.arange(len(self.robot)) - self.start[self.robot - 1]
        keep = rank < cfg.max_camera_messages
        robots, occ, far = self.robot[keep], self.occupant[keep], self.distance[keep] > cfg.close_distance
        payload = KIND_FEATURES[self.occupants.kind[occ]] | far.astype(np.int64)
        dtype = np.int64 if layout.width <= 62 else object
        value = (robots.astype(dtype) << (layout.tag_bits + layout.payload - layout.primary_bits)) | (
            payload.astype(dtype) << (layout.payload - 3)
        )
        return robots, value


def look(
    bodies: Bodies, headings: np.ndarray, occupants: Occupants, grid: Grid, cfg: WorldConfig,
    robots: np.ndarray | None = None, half_angle: float | None = None,
) -> CameraImage:  # fmt: skip
    """What the cameras of ``robots`` (indices from 1; default all) see, with the given headings
    (``half_angle=180``: all around them, as a SCAN sweeps)."""
    idx = np.arange(1, len(bodies) + 1) if robots is None else robots
    rx, ry = bodies.x[idx - 1], bodies.y[idx - 1]
    qi, pi = grid.candidates(rx, ry, cfg.vision_range)
    keep, d, b = cone_filter(occupants.x[pi] - rx[qi], occupants.y[pi] - ry[qi], headings[qi], cfg, half_angle)
    robot, occ = idx[qi[keep]], pi[keep]
    order = np.lexsort((occ, d, robot))
    return CameraImage(
        occupants, robot[order], occ[order], d[order], b[order], headings, len(bodies),
        (bodies.version, occupants.version), robots is None,
    )  # fmt: skip


def graspable_in(image: CameraImage, j: int, heading: float, reach: float, cfg: WorldConfig) -> int | None:
    """The nearest small occupant robot ``j`` sees aligned with ``heading`` and within ``reach`` (+ its radius)."""
    a, b = int(image.start[j - 1]), int(image.start[j])
    if a == b:
        return None
    occ = image.occupant[a:b]
    kinds = image.occupants.kind[occ]
    diff = np.abs(image.bearing[a:b] - heading) % 360.0
    diff = np.minimum(diff, 360.0 - diff)
    small = (kinds == RAT) | (kinds == DUCK)
    ok = small & (diff <= cfg.align_tolerance) & (image.distance[a:b] <= reach + image.occupants.radius[occ])
    hits = np.flatnonzero(ok)
    return int(occ[hits[0]]) if len(hits) else None


def motion_messages(codec: SupervisorCodec, moving: np.ndarray, quadrants: np.ndarray) -> np.ndarray:
    """The motion detector's messages: type ``00`` and its quadrant, addressed to each moving robot."""
    return codec.encode(moving, np.full(len(moving), MOTION), quadrants)

"""The television camera's image processor and the shared motion detector (paper §III–IV).

Each step, per robot, the occupants in its vision cone become external messages in that
robot's external segment with the paper's coding, nearest first, up to a configurable
number: size (0 large, 1 small), legs (0 two, 1 four), range (0 close, 1 far, by the
configurable close distance). A payload wider than three bits is padded with 0s.

The motion detector ("a motion detection device which could identify all robot's that
were in motion") posts, each step, one global message per moving robot, addressed to it,
whose content is type ``00`` and the robot's quadrant.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from mrcps.mrc.robot import RobotState
from mrcps.sim.world import Body, Occupant, WorldConfig, angle_diff, bearing

__all__ = ["Sighting", "camera_payload", "decode_image", "in_cone"]


@dataclass(frozen=True)
class Sighting:
    """An occupant in a robot's vision cone."""

    occupant: Occupant
    distance: float
    bearing: float


def in_cone(body: Body, state: RobotState, occupants: Sequence[Occupant], cfg: WorldConfig) -> list[Sighting]:
    """The occupants in the vision cone (within range and half-angle), nearest first."""
    out = []
    for o in occupants:
        d = math.hypot(o.x - body.x, o.y - body.y)
        if d > cfg.vision_range:
            continue
        b = bearing(body.x, body.y, o.x, o.y)
        if d == 0 or angle_diff(b, state.heading) <= cfg.cone_half_angle:
            out.append(Sighting(o, d, b))
    out.sort(key=lambda s: (s.distance, s.occupant.id))
    return out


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

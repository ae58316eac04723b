"""Internal: the arena drawn (Pillow) for :mod:`mrcps.sim.render`: palette, canvas, occupants, robots, events, key.

:func:`draw_world` and what it draws with; :mod:`mrcps.sim.render` re-exports the public names.
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mrcps.errors import ConfigError

if TYPE_CHECKING:
    from mrcps.sim.simulation import Simulation

__all__ = [
    "COLOURS",
    "EVENTS",
    "EVENT_LABELS",
    "GREY",
    "INK",
    "KEY_EVENTS",
    "KEY_LINE",
    "ROBOTS",
    "Canvas",
    "Event",
    "Trail",
    "draw_arena",
    "draw_key",
    "draw_scale_bar",
    "draw_world",
    "mono_font",
    "nice_length",
    "require_matplotlib",
    "require_pil",
    "robot_colour",
]

COLOURS = {"human": (40, 90, 200), "duck": (230, 190, 20), "rat": (120, 70, 30), "elephant": (120, 120, 120)}
INK, GREY = (20, 20, 20), (110, 110, 110)
ROBOTS = [(220, 40, 40), (30, 160, 60), (150, 40, 200), (240, 120, 0), (0, 160, 170), (200, 0, 120)]
#: metric → (event name, marker colour): the events marked on the arena and the plot (a catch in magenta,
#: a colour no occupant and none of the first robots wears, so that it is not read as a duck)
EVENTS = {
    "rats_caught": ("rat caught", (225, 0, 225)),
    "rats_grasped": ("rat grasped", (0, 140, 140)),
    "elephant_contacts": ("contact with Clyde", (200, 0, 0)),
    "robot_collisions": ("collision", (255, 90, 0)),
}
#: what the arena says beside a fresh event
EVENT_LABELS = {
    "rats_caught": "rat!",
    "rats_grasped": "rat!",
    "elephant_contacts": "Clyde!",
    "robot_collisions": "bump!",
}
#: the trajectory plot records the occupants' paths only up to this many occupants
PATH_LIMIT = 500


def require_pil() -> Any:
    """Pillow's ``(Image, ImageDraw)`` modules.

    Raises:
        ConfigError: Pillow is not installed (one line naming the ``render`` extra).
    """
    try:
        from PIL import Image, ImageDraw
    except ImportError:
        raise ConfigError("rendering needs Pillow: pip install 'mrcps[render]'") from None
    return Image, ImageDraw


def require_matplotlib() -> Any:
    """matplotlib's ``Figure`` class.

    Raises:
        ConfigError: matplotlib is not installed (one line naming the ``render`` extra).
    """
    try:
        from matplotlib.figure import Figure
    except ImportError:
        raise ConfigError("the trajectory plot needs matplotlib: pip install 'mrcps[render]'") from None
    return Figure


@cache
def mono_font(size: int) -> Any:
    """A monospaced font: matplotlib's DejaVu Sans Mono when installed, else Pillow's default."""
    from PIL import ImageFont

    spec = importlib.util.find_spec("matplotlib")
    for root in (spec.submodule_search_locations or []) if spec is not None else []:
        path = Path(root) / "mpl-data" / "fonts" / "ttf" / "DejaVuSansMono.ttf"
        if path.exists():
            return ImageFont.truetype(str(path), size)
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: the bitmap font only
        return ImageFont.load_default()


def robot_colour(index: int) -> tuple[int, int, int]:
    """A distinct colour per robot."""
    return ROBOTS[(index - 1) % len(ROBOTS)]


def _positions(line: dict[str, Any]) -> np.ndarray:
    """The robots' positions in a step line, shape ``(robots, 2)``."""
    robots = line["world"]["robots"]
    return np.array([(r["x"], r["y"]) for r in robots], dtype=np.float64).reshape(len(robots), 2)


class Trail:
    """The robots' positions over the last ``keep`` steps (every step if ``keep`` is ``None``)."""

    def __init__(self, keep: int | None = None) -> None:
        self.keep = keep
        self.points: list[np.ndarray] = []

    def add(self, line: dict[str, Any]) -> None:
        self.points.append(_positions(line))
        if self.keep is not None and len(self.points) > self.keep:
            del self.points[0]


# --- events ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Event:
    """Something worth marking: ``kind`` (a key of :data:`EVENTS`) happened to ``robot`` at step ``step``, at (x, y)."""

    step: int
    robot: int
    kind: str
    x: float
    y: float

    @property
    def name(self) -> str:
        """The event in words."""
        return EVENTS[self.kind][0]


# --- the arena -------------------------------------------------------------------------------


class Canvas:
    """World coordinates → pixels for an arena drawn ``size`` pixels across its longer side.

    ``view`` is the pixel box that shows (the arena's by default; a SHOW R picture shows a part of
    it, or more): labels are kept inside it.
    """

    def __init__(
        self,
        arena: dict[str, Any],
        size: float,
        origin: tuple[float, float] = (0, 0),
        view: tuple[float, float, float, float] | None = None,
    ) -> None:
        self.scale = size / max(arena["width"], arena["height"])
        self.w, self.h = int(arena["width"] * self.scale), int(arena["height"] * self.scale)
        self.ox, self.oy = origin
        box = (self.ox, self.oy, self.ox + self.w, self.oy + self.h)
        if view is not None:
            box = (max(box[0], view[0]), max(box[1], view[1]), min(box[2], view[2]), min(box[3], view[3]))
        self.view = box

    def clamp(self, x: float, width: float) -> float:
        """The left end of a label ``width`` pixels wide near ``x``, kept inside the view."""
        x0, _, x1, _ = self.view
        return min(max(x, x0 + 2), x1 - 2 - width)

    def pt(self, x: float, y: float) -> tuple[float, float]:
        return self.ox + x * self.scale, self.oy + self.h - y * self.scale


def draw_world(
    sim: Simulation,
    size: int = 480,
    *,
    trails: bool | int = True,
    events: Sequence[Event] = (),
    recent: int = 0,
) -> Any:
    """The arena now: quadrants (tinted by lock holder), occupants, robots with vision cones.

    Args:
        sim: the simulation.
        size: pixels along the arena's longer side.
        trails: every robot's whole path (``True``), none (``False``) or its last ``n`` steps.
        events: events to mark where they happened (a small mark each).
        recent: events of the last ``recent`` steps are marked large, with their name.

    Raises:
        ConfigError: Pillow is not installed.
    """
    from mrcps.sim.tracefile import header, world_json

    image_mod, draw_mod = require_pil()
    head = header(sim)
    c = Canvas(head["arena"], size)
    img = image_mod.new("RGB", (c.w, c.h), (255, 255, 255))
    snaps = sim.bodies.snapshots
    keep = len(snaps) if trails is True else int(trails)
    trail = snaps[-keep:] if keep > 1 else []
    line = {"step": sim.step_index, "world": world_json(sim)}
    draw_arena(draw_mod.Draw(img, "RGBA"), head, line, c, trail, events, recent, thin=trails is True)
    return img


def draw_arena(
    d: Any,
    head: dict[str, Any],
    line: dict[str, Any],
    c: Canvas,
    trail: Sequence[np.ndarray],
    events: Sequence[Event],
    recent: int,
    *,
    thin: bool = False,
    scale_bar: bool = True,
) -> None:
    """The arena of one step line: ``trail`` holds the robots' recent positions, oldest first (``scale_bar``:
    one at the bottom left)."""
    arena, world, pt = head["arena"], line["world"], c.pt
    width, height = arena["width"], arena["height"]
    gx, gy = arena["grid"]
    for q, holder in enumerate(world["locks"]):
        if holder:
            col, row = q % gx, q // gx
            x0, y0 = pt(col * width / gx, (row + 1) * height / gy)
            x1, y1 = pt((col + 1) * width / gx, row * height / gy)
            d.rectangle([x0, y0, x1, y1], fill=(*robot_colour(holder), 35))
    for i in range(1, gx):
        d.line([pt(i * width / gx, 0), pt(i * width / gx, height)], fill=(200, 200, 200))
    for i in range(1, gy):
        d.line([pt(0, i * height / gy), pt(width, i * height / gy)], fill=(200, 200, 200))
    robots, occupants, radius = world["robots"], world["occupants"], arena["occupant_radius"]
    half, rr = arena["cone_half_angle"], arena["vision_range"] * c.scale
    for r in robots:
        colour = robot_colour(r["robot"])
        cx, cy = pt(r["x"], r["y"])
        d.pieslice([cx - rr, cy - rr, cx + rr, cy + rr], -(r["heading"] + half), -(r["heading"] - half),
                   fill=(*colour, 28))  # fmt: skip
        if len(trail) > 1:
            i = r["robot"] - 1
            d.line([pt(float(s[i, 0]), float(s[i, 1])) for s in trail], fill=(*colour, 140), width=1 if thin else 2)
    elephants = sum(o[0] == "elephant" for o in occupants)
    for kind, ox, oy, _heading in occupants:
        x, y = pt(ox, oy)
        rad = max(2.0, radius[kind] * c.scale)
        d.ellipse([x - rad, y - rad, x + rad, y + rad], fill=COLOURS[kind])
        if kind == "elephant" and elephants == 1:
            font = mono_font(10)
            tx = c.clamp(x - 14, d.textlength("Clyde", font=font))
            ty = y + rad + 1 if y + rad + 14 <= c.view[3] else y - rad - 13
            d.text((tx, ty), "Clyde", fill=GREY, font=font)
    for r in robots:
        colour = robot_colour(r["robot"])
        for i in r["sees"]:
            kind, ox, oy, _heading = occupants[i]
            x, y = pt(ox, oy)
            rad = max(2.0, radius[kind] * c.scale) + 3
            d.ellipse([x - rad, y - rad, x + rad, y + rad], outline=colour, width=2)
    body = arena["robot_radius"]
    _draw_events(d, c, events, line["step"], recent, max(3.0, body * c.scale))
    for r in robots:
        colour = robot_colour(r["robot"])
        x, y = pt(r["x"], r["y"])
        rad = max(3.0, body * c.scale)
        d.ellipse([x - rad, y - rad, x + rad, y + rad], fill=colour, outline=(0, 0, 0))
        hx = x + 2 * rad * math.cos(math.radians(r["heading"]))
        hy = y - 2 * rad * math.sin(math.radians(r["heading"]))
        d.line([(x, y), (hx, hy)], fill=(0, 0, 0), width=2)
    d.rectangle([c.ox, c.oy, c.ox + c.w - 1, c.oy + c.h - 1], outline=(0, 0, 0))
    if scale_bar:
        draw_scale_bar(d, c.ox + 10, c.oy + c.h - 9, c.scale, max(width, height))


#: an old event's mark fades over this many steps, to this opacity (of 255)
MARK_FADE, MARK_FLOOR = 250, 50


def _draw_events(d: Any, c: Canvas, events: Sequence[Event], now: int, recent: int, body: float = 0.0) -> None:
    """Old events as small marks; the last ``recent`` steps' as rings with their name (a ring starts
    just outside a robot's disc, ``body`` pixels in radius, which is drawn over it)."""
    for e in events:
        x, y = c.pt(e.x, e.y)
        colour = EVENTS[e.kind][1]
        age = now - e.step
        if age < recent:
            r = max(8.0, body + 4) + 10 * age / max(1, recent)
            fade = int(255 * (1 - 0.7 * age / max(1, recent)))
            d.ellipse([x - r, y - r, x + r, y + r], outline=(*colour, fade), width=3)
            label, font = EVENT_LABELS[e.kind], mono_font(11)
            width = d.textlength(label, font=font)
            tx = c.clamp(x - width / 2, width)
            ty = y - r - 15 if y - r - 15 >= c.view[1] + 2 else y + r + 2  # above the ring, or below at the top
            d.text((tx, ty), label, fill=(*colour, fade), font=font)
        else:  # fading over MARK_FADE steps to a floor, so that a lively run's marks do not bury the arena
            alpha = max(MARK_FLOOR, int(200 - (200 - MARK_FLOOR) * (age - recent) / MARK_FADE))
            _mark(d, e.kind, x, y, 3.5, (*colour, alpha))


def _mark(d: Any, kind: str, x: float, y: float, r: float, colour: tuple[int, ...]) -> None:
    """A small mark: a star for a rat, a cross for Clyde or a collision."""
    if kind.startswith("rats"):
        star = [
            (x + (r if k % 2 == 0 else r / 2.4) * math.cos(math.radians(90 + 36 * k)),
             y - (r if k % 2 == 0 else r / 2.4) * math.sin(math.radians(90 + 36 * k)))
            for k in range(10)
        ]  # fmt: skip
        d.polygon(star, fill=colour)
    else:
        d.line([(x - r, y - r), (x + r, y + r)], fill=colour, width=2)
        d.line([(x - r, y + r), (x + r, y - r)], fill=colour, width=2)


def draw_key(d: Any, x: int, y: int, *, robots: int = 1) -> None:
    """Two lines: the occupants' colours, then the events' marks (a collision only with two robots or more)."""
    x0 = x
    for kind, colour in COLOURS.items():
        d.ellipse([x, y + 3, x + 8, y + 11], fill=colour)
        name = "Clyde" if kind == "elephant" else kind
        d.text((x + 11, y), name, fill=GREY, font=mono_font(11))
        x += 20 + 7 * len(name)
    x, y = x0, y + KEY_LINE
    for kind in KEY_EVENTS if robots > 1 else KEY_EVENTS[:-1]:
        name, colour = EVENTS[kind]
        _mark(d, kind, x + 4, y + 7, 5.0, colour)
        d.text((x + 11, y), name, fill=GREY, font=mono_font(11))
        x += 20 + 7 * len(name)


#: the events the key names, in its order
KEY_EVENTS = ("rats_caught", "elephant_contacts", "robot_collisions")
#: the height of one line of the key, in pixels
KEY_LINE = 16


def nice_length(span: float) -> float:
    """A round length (1, 2 or 5 times a power of ten) of about a fifth of ``span``, for a scale bar.

    Examples:
        >>> nice_length(100.0), nice_length(60.0), nice_length(7.0)
        (20.0, 10.0, 1.0)
    """
    target = span / 5
    power = 10.0 ** math.floor(math.log10(target))
    return max((m * power for m in (1.0, 2.0, 5.0) if m * power <= target), default=power)


def draw_scale_bar(d: Any, x: float, y: float, scale: float, span: float) -> None:
    """A bar :func:`nice_length` (``span``) world units long, its left end at (x, y), ``scale`` pixels a unit."""
    length = nice_length(span)
    px = length * scale
    font = mono_font(10)
    label = f"{length:g} units"
    width = max(px, d.textlength(label, font=font))
    d.rectangle([x - 3, y - 15, x + width + 3, y + 4], fill=(255, 255, 255, 190))
    d.line([(x, y), (x + px, y)], fill=INK, width=2)
    d.line([(x, y - 4), (x, y + 3)], fill=INK, width=1)
    d.line([(x + px, y - 4), (x + px, y + 3)], fill=INK, width=1)
    d.text((x, y - 15), label, fill=INK, font=font)

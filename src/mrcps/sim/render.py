"""Pictures of the world: frames with a heads-up display, animations, trajectory plots, SHOW R views.

Every picture of a run is drawn from its trace lines (:mod:`mrcps.sim.tracefile`: the header and
one step line per list), never from the live simulation, so ``mrcps sim --render`` and ``mrcps
replay --render`` share one drawing code and a replay's GIF is the run's byte for byte.

* :func:`draw_world` draws the arena now (Pillow): quadrants tinted by their lock holder,
  occupants, robots with their vision cones, what each camera posted ringed in the robot's
  colour, and the run's events where they happened.
* :class:`Animator` takes a run's step lines (or observes a
  :class:`~mrcps.sim.simulation.Simulation`) and writes an animated GIF whose frames carry a
  heads-up display beside the arena: the step, each robot's commands, the message list decoded
  by segment (the line's ``list``: camera payloads as the occupant and its range, control
  payloads through the robot's codebook, lock messages as their type and quadrant) and the
  events (a rat caught or grasped, a contact with Clyde, a collision), marked on the arena when
  they happen.
* :class:`TrajectoryPlot` records a run's paths and events from its lines and draws the
  trajectory plot (:func:`mrcps.sim.figures.trajectories`, matplotlib).
* :func:`show_view` is SHOW R: one robot's vision-cone view as a PNG.

Events are the line's ``events``: the per-step increments of the run's metrics
(:class:`EventLog`), so they are exactly what ``mrcps sim`` counts.

Needs the ``render`` extra (``pip install 'mrcps[render]'``: Pillow, matplotlib); without it
the constructors and functions raise :class:`~mrcps.errors.ConfigError` saying so in one line.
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
    from mrcps.trace import StepRecord

__all__ = [
    "EVENTS",
    "Animator",
    "Event",
    "EventLog",
    "TrajectoryPlot",
    "decode_list",
    "draw_world",
    "save_trajectories",
    "show_view",
]

COLOURS = {"human": (40, 90, 200), "duck": (230, 190, 20), "rat": (120, 70, 30), "elephant": (120, 120, 120)}
_INK, _GREY = (20, 20, 20), (110, 110, 110)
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


def _pil() -> Any:
    try:
        from PIL import Image, ImageDraw
    except ImportError:
        raise ConfigError("rendering needs Pillow: pip install 'mrcps[render]'") from None
    return Image, ImageDraw


def _matplotlib() -> Any:
    try:
        from matplotlib.figure import Figure
    except ImportError:
        raise ConfigError("the trajectory plot needs matplotlib: pip install 'mrcps[render]'") from None
    return Figure


@cache
def _font(size: int) -> Any:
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


# --- what a picture is drawn from ----------------------------------------------------------


def _positions(line: dict[str, Any]) -> np.ndarray:
    """The robots' positions in a step line, shape ``(robots, 2)``."""
    robots = line["world"]["robots"]
    return np.array([(r["x"], r["y"]) for r in robots], dtype=np.float64).reshape(len(robots), 2)


class _Trail:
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


class EventLog:
    """The events of a run, from its step lines' ``events`` (or, as an observer, from the simulation).

    Examples:
        >>> from mrcps.sim.scenario import load_scenario
        >>> from mrcps.sim.simulation import Simulation
        >>> sim = Simulation(load_scenario("clyde"), seed=0)
        >>> log = EventLog(); sim.observers.append(log)
        >>> _ = list(sim.run(60))
        >>> sum(e.kind == "rats_caught" for e in log.events) == sim.metrics_json()["rats_caught"]
        True
    """

    def __init__(self) -> None:
        self.events: list[Event] = []

    def __call__(self, sim: Simulation, record: StepRecord) -> None:
        """Observe one step."""
        from mrcps.sim.tracefile import events_json, world_json

        events = events_json(sim)
        if events:
            self.add({"step": sim.step_index, "events": events, "world": world_json(sim)})

    def add(self, line: dict[str, Any]) -> None:
        """Take the events of one step line (each at its robot's position in that line)."""
        robots = line["world"]["robots"]
        for e in line["events"]:
            r = robots[e["robot"] - 1]
            self.events.extend([Event(line["step"], e["robot"], e["kind"], r["x"], r["y"])] * e["count"])


# --- the list, decoded -----------------------------------------------------------------------


def segments(decoded: Sequence[dict[str, Any]]) -> list[tuple[str, list[tuple[str, str]]]]:
    """Decoded messages (a step line's ``list``) grouped by segment: ``[(segment, [(message, meaning), …]), …]``."""
    groups: dict[str, list[tuple[str, str]]] = {}
    for d in decoded:
        groups.setdefault(d["segment"], []).append((d["message"], d["meaning"]))
    return list(groups.items())


def decode_list(sim: Simulation, messages: Sequence[str]) -> list[tuple[str, list[tuple[str, str]]]]:
    """The messages grouped by segment, each with what it says: ``[(segment, [(message, meaning), …]), …]``.

    Segments come in list order (global, then each robot's external, internal, control and
    posted-global segments). Camera messages read as the occupant and its range, control
    messages as the robot's command (through its codebook), lock messages as their type and
    quadrant, addressed messages as their addressee and content
    (:func:`mrcps.sim.tracefile.decode_message`).
    """
    from mrcps.sim.tracefile import decode_list as decoded

    return segments(decoded(sim, messages))


# --- the arena -------------------------------------------------------------------------------


class _Canvas:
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

    image_mod, draw_mod = _pil()
    head = header(sim)
    c = _Canvas(head["arena"], size)
    img = image_mod.new("RGB", (c.w, c.h), (255, 255, 255))
    snaps = sim.bodies.snapshots
    keep = len(snaps) if trails is True else int(trails)
    trail = snaps[-keep:] if keep > 1 else []
    line = {"step": sim.step_index, "world": world_json(sim)}
    _draw_arena(draw_mod.Draw(img, "RGBA"), head, line, c, trail, events, recent, thin=trails is True)
    return img


def _draw_arena(
    d: Any,
    head: dict[str, Any],
    line: dict[str, Any],
    c: _Canvas,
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
            font = _font(10)
            tx = c.clamp(x - 14, d.textlength("Clyde", font=font))
            ty = y + rad + 1 if y + rad + 14 <= c.view[3] else y - rad - 13
            d.text((tx, ty), "Clyde", fill=_GREY, font=font)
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
        _scale_bar(d, c.ox + 10, c.oy + c.h - 9, c.scale, max(width, height))


#: an old event's mark fades over this many steps, to this opacity (of 255)
MARK_FADE, MARK_FLOOR = 250, 50


def _draw_events(d: Any, c: _Canvas, events: Sequence[Event], now: int, recent: int, body: float = 0.0) -> None:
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
            label, font = EVENT_LABELS[e.kind], _font(11)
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


def _draw_key(d: Any, x: int, y: int, *, robots: int = 1) -> None:
    """Two lines: the occupants' colours, then the events' marks (a collision only with two robots or more)."""
    x0 = x
    for kind, colour in COLOURS.items():
        d.ellipse([x, y + 3, x + 8, y + 11], fill=colour)
        name = "Clyde" if kind == "elephant" else kind
        d.text((x + 11, y), name, fill=_GREY, font=_font(11))
        x += 20 + 7 * len(name)
    x, y = x0, y + _KEY_LINE
    for kind in KEY_EVENTS if robots > 1 else KEY_EVENTS[:-1]:
        name, colour = EVENTS[kind]
        _mark(d, kind, x + 4, y + 7, 5.0, colour)
        d.text((x + 11, y), name, fill=_GREY, font=_font(11))
        x += 20 + 7 * len(name)


#: the events the key names, in its order
KEY_EVENTS = ("rats_caught", "elephant_contacts", "robot_collisions")
_KEY_LINE = 16


def nice_length(span: float) -> float:
    """A round length (1, 2 or 5 times a power of ten) of about a fifth of ``span``, for a scale bar.

    Examples:
        >>> nice_length(100.0), nice_length(60.0), nice_length(7.0)
        (20.0, 10.0, 1.0)
    """
    target = span / 5
    power = 10.0 ** math.floor(math.log10(target))
    return max((m * power for m in (1.0, 2.0, 5.0) if m * power <= target), default=power)


def _scale_bar(d: Any, x: float, y: float, scale: float, span: float) -> None:
    """A bar :func:`nice_length` (``span``) world units long, its left end at (x, y), ``scale`` pixels a unit."""
    length = nice_length(span)
    px = length * scale
    font = _font(10)
    label = f"{length:g} units"
    width = max(px, d.textlength(label, font=font))
    d.rectangle([x - 3, y - 15, x + width + 3, y + 4], fill=(255, 255, 255, 190))
    d.line([(x, y), (x + px, y)], fill=_INK, width=2)
    d.line([(x, y - 4), (x, y + 3)], fill=_INK, width=1)
    d.line([(x + px, y - 4), (x + px, y + 3)], fill=_INK, width=1)
    d.text((x, y - 15), label, fill=_INK, font=font)


# --- the heads-up display --------------------------------------------------------------------

_LINE = 14
#: a wrapped line's continuation is indented this many pixels more than its first line
_HANG = 14


def wrap(text: str, chars: int) -> list[str]:
    """``text`` in lines of at most ``chars`` characters, broken after ``"; "``, ``", "`` or a space
    (a word longer than a line is broken inside), never cut short.

    Examples:
        >>> wrap("robot2.control (4): HALT; LEFT; FAST; ALIGN", 24)
        ['robot2.control (4):', 'HALT; LEFT; FAST; ALIGN']
    """
    import textwrap

    return textwrap.wrap(text, max(4, chars), break_on_hyphens=False) or [""]


class _Panel:
    """Lines of text down a column: a line too long for it wraps, hanging under its start; text stops
    when the column is full."""

    def __init__(self, d: Any, x: int, y: int, width: int, bottom: int) -> None:
        self.d, self.x, self.y, self.width, self.bottom = d, x, y, width, bottom
        self.font, self.bold = _font(11), _font(12)

    def chars(self, indent: int = 0, *, bold: bool = False) -> int:
        """How many characters fit on a line at ``indent`` pixels (the font is monospaced)."""
        font = self.bold if bold else self.font
        char = float(font.getlength("m")) if hasattr(font, "getlength") else 7.0
        return max(4, int((self.width - indent) // max(1.0, char)))

    def lines(self, text: str, indent: int = 0, *, bold: bool = False) -> list[tuple[str, int]]:
        """``text`` wrapped to the column: ``(line, indent)`` pairs, the continuations hanging."""
        first, *rest = wrap(text, self.chars(indent, bold=bold))
        if rest:  # the rest hangs under the start: wrap it again to the narrower lines
            rest = wrap(" ".join(rest), self.chars(indent + _HANG, bold=bold))
        return [(first, indent)] + [(part, indent + _HANG) for part in rest]

    def room(self, lines: int = 1) -> bool:
        return self.y + lines * _LINE <= self.bottom

    def line(self, text: str, fill: tuple[int, int, int] = _INK, indent: int = 0, *, bold: bool = False) -> bool:
        """Draw ``text`` (wrapped); ``False`` when the column had no room for all of it."""
        for part, at in self.lines(text, indent, bold=bold):
            if not self.room():
                return False
            self.d.text((self.x + at, self.y), part, fill=fill, font=self.bold if bold else self.font)
            self.y += _LINE
        return True

    def rule(self) -> None:
        if self.room(2):
            self.d.line([(self.x, self.y + 4), (self.x + self.width, self.y + 4)], fill=(200, 200, 200))
            self.y += 9


def stride_text(every: int) -> str:
    """What a GIF's frames are: ``"a frame every step"`` or ``"a frame every 5 steps"``."""
    return "a frame every step" if every <= 1 else f"a frame every {every} steps"


def _draw_hud(
    d: Any,
    head: dict[str, Any],
    line: dict[str, Any],
    p: _Panel,
    events: Sequence[Event],
    total: int | None,
    every: int = 1,
) -> None:
    metrics = line["metrics"]
    p.line(f"{head['scenario']} · seed {head['seed']}", bold=True)
    of = f" / {total}" if total is not None else ""
    p.line(f"step {line['step']}{of} · {stride_text(every)}", bold=True)
    p.line(f"rats caught {metrics['rats_caught'] + metrics['rats_grasped']} · Clyde contacts "
           f"{metrics['elephant_contacts']}", _GREY)  # fmt: skip
    p.rule()
    robots, world = line["robots"], line["world"]["robots"]
    for r in world[:8]:
        j = r["robot"]
        p.line(f"robot {j} {robots[str(j)]['name']} · {r['motion']} · heading {r['heading']:.0f}°", robot_colour(j))
        p.line("commands: " + (", ".join(robots[str(j)]["commands"]) or "—"), _INK, 14)
    if len(world) > 8:
        p.line(f"(+{len(world) - 8} more robots)", _GREY)
    p.rule()
    p.line(f"message list ({len(line['messages'])})", bold=True)
    budget = (p.bottom - p.y - 4 * _LINE - 9) // _LINE  # leave room for the events
    for text, colour, indent in _list_lines(line["list"], budget, compact=len(world) > 1, panel=p):
        p.line(text, colour, indent)
    p.rule()
    p.line("events", bold=True)
    for e in events[-3:][::-1]:
        p.line(f"step {e.step}: {e.name} (robot {e.robot})", EVENTS[e.kind][1], 14)
    if not events:
        p.line("none yet", _GREY, 14)


def _list_lines(
    decoded: Sequence[dict[str, Any]], budget: int, *, compact: bool, panel: _Panel | None = None
) -> list[tuple[str, tuple[int, int, int], int]]:
    """The decoded list (a step line's ``list``) as at most ``budget`` lines: a heading per segment and its messages
    (or, ``compact``, one entry per segment), ending with how many messages did not fit.

    With a ``panel``, an entry too long for it is wrapped onto lines of its own (each counted in the
    budget), so no message is cut short: a segment that does not fit whole is left out and counted.
    """
    if not decoded:
        return [("(empty: nothing fires)", _GREY, 14)]
    lines: list[tuple[str, tuple[int, int, int], int]] = []
    shown = 0
    for segment, rows in segments(decoded):
        if compact:
            block = [(f"{segment} ({len(rows)}): " + "; ".join(m for _, m in rows), _INK, 0)]
        else:
            keep = rows if len(rows) <= 4 else rows[:3]
            block = [(segment, _GREY, 0)] + [(f"{bits}  {meaning}", _INK, 14) for bits, meaning in keep]
            if len(keep) < len(rows):
                block.append((f"+{len(rows) - len(keep)} more", _GREY, 14))
        if panel is not None:
            block = [(part, colour, at) for text, colour, indent in block for part, at in panel.lines(text, indent)]
        last = shown + len(rows) == len(decoded)
        room = budget - len(lines) - (0 if last else 1)  # keep a line to say what did not fit
        if len(block) > room:
            room = budget - len(lines) - 1
            if room >= 2 and not compact and panel is None:  # the segment's first messages
                lines += block[:room]
                shown += room - 1
            break
        lines += block
        shown += len(rows)
    if shown < len(decoded):
        lines.append((f"… {len(decoded) - shown} more messages", _GREY, 0))
    return lines


class Animator:
    """Collects a frame every ``every`` steps and writes a GIF, from a run's trace lines.

    Feed it the trace's header and step lines (:meth:`add`: ``mrcps sim --render`` and ``mrcps
    replay --render`` both do, so a replay's GIF is the run's), or make it an observer of a
    :class:`Simulation` (it builds the lines itself). Each frame is the arena (``size`` pixels
    across, the robots' last 60 steps as a trail) with a heads-up display beside it (``panel``
    pixels wide). Frames are taken at steps ``start``, ``start + every``, …; events between
    frames are kept and marked on later frames.

    Args:
        every: a frame every this many steps.
        size: the arena's size in pixels.
        steps: the run's length, shown as ``step t / steps``.
        panel: the display's width in pixels (0: no display).
        start: the first step drawn (earlier lines only feed the trails and events).

    Raises:
        ConfigError: Pillow is not installed.
    """

    TRAIL = 60

    def __init__(
        self, every: int = 1, size: int = 400, *, steps: int | None = None, panel: int = 330, start: int = 0
    ) -> None:
        _pil()
        self.every = max(1, every)
        self.size = size
        self.steps = steps
        self.panel = panel
        self.start = start
        self.frames: list[Any] = []
        self.log = EventLog()
        self.head: dict[str, Any] | None = None
        self._trail = _Trail(self.TRAIL)

    def __call__(self, sim: Simulation, record: StepRecord) -> None:
        """Observe one step."""
        from mrcps.sim.tracefile import header, step_line

        if self.head is None:
            self.head = header(sim, self.steps)
        self.add(step_line(sim, record))

    def add(self, line: dict[str, Any], head: dict[str, Any] | None = None) -> None:
        """Take one step line (``head``: the trace's header, needed with the first line)."""
        if head is not None:
            self.head = head
        self.log.add(line)
        self._trail.add(line)
        t = line["step"]
        if t >= self.start and (t - self.start) % self.every == 0:
            self.frames.append(self.frame(line))

    def frame(self, line: dict[str, Any]) -> Any:
        """One step line's picture: the arena and, beside it, the heads-up display."""
        if self.head is None:
            raise ConfigError("the animator needs the trace's header before its first step line")
        image_mod, draw_mod = _pil()
        c = _Canvas(self.head["arena"], self.size, (0, 0))
        height = max(c.h, 380 if self.panel else 0)
        img = image_mod.new("RGB", (c.w + self.panel, height), (255, 255, 255))
        d = draw_mod.Draw(img, "RGBA")
        _draw_arena(d, self.head, line, c, self._trail.points, self.log.events, 6 * self.every)
        if self.panel:
            d.rectangle([c.w, 0, c.w + self.panel, height], fill=(250, 250, 248))
            d.line([(c.w, 0), (c.w, height)], fill=(0, 0, 0))
            if "robots" in line:
                panel = _Panel(d, c.w + 10, 8, self.panel - 18, height - 24 - _KEY_LINE)  # the key below
                _draw_hud(d, self.head, line, panel, self.log.events, self.steps, self.every)
            _draw_key(d, c.w + 10, height - 20 - _KEY_LINE, robots=len(self.head["names"]))
        return img

    def comment(self) -> str:
        """The GIF's comment: the run and the frame stride (``"clyde, seed 0: a frame every 5 steps from step 0"``)."""
        head = self.head or {}
        run = f"{head.get('scenario', 'mrcps')}, seed {head.get('seed', '?')}"
        return f"{run}: {stride_text(self.every)} from step {self.start}"

    def save(self, path: str | Path, fps: int = 12) -> Path:
        """Write the frames as an animated GIF (the last frame held for two seconds; its comment is
        :meth:`comment`, which says the frame stride as the display does).

        Raises:
            ConfigError: no frames were collected.
        """
        if not self.frames:
            raise ConfigError("no frames to write")
        path = Path(path)
        first, *rest = self.frames
        duration = [int(1000 / fps)] * len(self.frames)
        duration[-1] = 2000
        first.save(path, save_all=True, append_images=rest, duration=duration, loop=0, optimize=False,
                   comment=self.comment().encode())  # fmt: skip
        return path


# --- the trajectory plot ---------------------------------------------------------------------


class TrajectoryPlot:
    """Records a run's paths and events from its trace lines, and draws its trajectory plot (matplotlib).

    Feed it the trace's lines (:meth:`add`) or make it an observer of a :class:`Simulation`.
    The occupants' paths are recorded for up to :data:`PATH_LIMIT` occupants, broken where a
    caught rat reappears elsewhere. The figure is drawn by :func:`mrcps.sim.figures.trajectories`.

    Raises:
        ConfigError: matplotlib is not installed.
    """

    def __init__(self) -> None:
        _matplotlib()
        self.log = EventLog()
        self.head: dict[str, Any] | None = None
        self.robots = _Trail()
        self.occupant_x: list[list[float]] = []
        self.occupant_y: list[list[float]] = []
        self.last: dict[str, Any] | None = None

    def __call__(self, sim: Simulation, record: StepRecord) -> None:
        """Observe one step."""
        from mrcps.sim.tracefile import header, step_line

        if self.head is None:
            self.head = header(sim)
        self.add(step_line(sim, record))

    def add(self, line: dict[str, Any], head: dict[str, Any] | None = None) -> None:
        """Take one step line (``head``: the trace's header, needed with the first line)."""
        if head is not None:
            self.head = head
        self.log.add(line)
        self.robots.add(line)
        occupants = line["world"]["occupants"]
        if len(occupants) <= PATH_LIMIT:
            self.occupant_x.append([o[1] for o in occupants])
            self.occupant_y.append([o[2] for o in occupants])
        self.last = line

    def save(self, path: str | Path, *, dpi: int = 110, csv: bool = False) -> Path:
        """Draw the plot of the lines so far at ``path`` (PNG, SVG or PDF by its extension; ``csv``:
        the robots' paths beside it, ``OUT.csv``).

        Raises:
            ConfigError: no step line was given, or matplotlib is missing.
        """
        from mrcps.sim.figures import trajectories

        if self.head is None or self.last is None:
            raise ConfigError("no steps to plot")
        return trajectories(self.head, self, path, dpi=dpi, csv=csv)


def save_trajectories(sim: Simulation, path: str | Path, plot: TrajectoryPlot | None = None) -> Path:
    """The trajectory plot of ``sim``'s run (events and paths need ``plot`` to have observed it).

    Raises:
        ConfigError: matplotlib is not installed.
    """
    from mrcps.sim.tracefile import header, world_json

    if plot is None:
        plot = TrajectoryPlot()
        plot.add({"step": sim.step_index, "events": [], "world": world_json(sim)}, header(sim))
        plot.robots.points = list(sim.bodies.snapshots)
    return plot.save(path)


# --- SHOW R ----------------------------------------------------------------------------------


def show_view(sim: Simulation, robot: int, path: str | Path, size: int = 320) -> Path:
    """SHOW R: robot ``robot``'s vision-cone view as a PNG, with a caption naming the robot and the step.

    The picture is ``size`` pixels square around the robot, one vision range each way, drawn at
    that scale (labels at their own size, kept inside the picture; outside the arena grey, outside
    the cone dimmed), and a caption band below it: the robot, its name, the step, its heading and
    motion, what its camera posted, and a scale bar.

    Raises:
        ConfigError: Pillow is not installed, or there is no robot ``robot``.
    """
    from mrcps.sim.tracefile import header, world_json

    image_mod, draw_mod = _pil()
    if not 1 <= robot <= sim.n:
        raise ConfigError(f"SHOW {robot}: no such robot (robots are 1..{sim.n})")
    head, cfg = header(sim), sim.cfg
    body, st = sim.bodies[robot - 1], sim.mrc.robots[robot - 1].state
    scale = size / (2 * cfg.vision_range)
    arena_px = scale * max(cfg.width, cfg.height)
    origin = (size / 2 - body.x * scale, size / 2 - (cfg.height - body.y) * scale)
    c = _Canvas(head["arena"], arena_px, origin, view=(0, 0, size, size))
    full = image_mod.new("RGB", (size, size), (200, 200, 200))
    d = draw_mod.Draw(full, "RGBA")
    d.rectangle([c.ox, c.oy, c.ox + c.w, c.oy + c.h], fill=(255, 255, 255))
    line = {"step": sim.step_index, "world": world_json(sim)}
    _draw_arena(d, head, line, c, [], (), 0, scale_bar=False)
    mask = image_mod.new("L", full.size, 90)
    half = cfg.cone_half_angle
    draw_mod.Draw(mask).pieslice([0, 0, size, size], -(st.heading + half), -(st.heading - half), fill=255)
    dim = image_mod.new("RGB", full.size, (255, 255, 255))
    view = image_mod.composite(full, image_mod.blend(dim, full, 0.25), mask)
    caption = _show_caption(sim, robot, st)
    band = 8 + 14 * len(caption) + 22
    out = image_mod.new("RGB", (size, size + band), (250, 250, 248))
    out.paste(view, (0, 0))
    od = draw_mod.Draw(out, "RGBA")
    od.line([(0, size), (size, size)], fill=(0, 0, 0))
    y = size + 6
    for k, text in enumerate(caption):
        od.text((6, y), text, fill=robot_colour(robot) if k == 0 else _INK, font=_font(12 if k == 0 else 11))
        y += 14
    _scale_bar(od, 10, size + band - 8, scale, 2 * cfg.vision_range)
    path = Path(path)
    out.save(path)
    return path


def _show_caption(sim: Simulation, robot: int, st: Any) -> list[str]:
    """The SHOW R caption: who and when, then what the camera posted (wrapped to the picture)."""
    name = sim.mrc.specs[robot - 1].name
    motion = st.motion or "halted"
    first = f"SHOW {robot} · {name} · step {sim.step_index}"
    second = f"heading {st.heading:.0f}° · {motion}"
    seen = sim.camera_log.get(robot, [])
    kinds = ["Clyde" if s.occupant.kind == "elephant" else s.occupant.kind for _, s in seen]
    words = ", ".join(f"{k} {s.distance:.0f} away" for k, (_, s) in zip(kinds, seen, strict=True)) or "nothing"
    return [first, second, *wrap(f"camera posted: {words}", 46)]

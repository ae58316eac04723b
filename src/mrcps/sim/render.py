"""Pictures of the world: frames with a heads-up display, animations, trajectory plots, SHOW R views.

* :func:`draw_world` draws the arena now (Pillow): quadrants tinted by their lock holder,
  occupants, robots with their vision cones, what each camera posted ringed in the robot's
  colour, and the run's events where they happened.
* :class:`Animator` observes a :class:`~mrcps.sim.simulation.Simulation` and writes an animated
  GIF whose frames carry a heads-up display beside the arena: the step, each robot's commands,
  the message list decoded by segment (:meth:`~mrcps.mrc.tags.TagLayout.decode`; camera payloads
  through :func:`~mrcps.sim.camera.decode_image`, control payloads through the robot's codebook)
  and the events (a rat caught or grasped, a contact with Clyde, a collision), marked on the
  arena when they happen.
* :class:`TrajectoryPlot` observes a run and draws its trajectory plot with matplotlib (Agg,
  no display): axes in world units, every robot's path with start (circle) and end (square)
  markers, the events on the paths, the occupants' paths faint.
* :func:`show_view` is SHOW R: one robot's vision-cone view as a PNG.

Events come from the per-step changes of the run's metrics (:class:`EventLog`), so they are
exactly what ``mrcps sim`` counts.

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

from mrcps.errors import ConfigError, MrcpsError
from mrcps.sim.camera import decode_image
from mrcps.sim.metrics import METRICS

if TYPE_CHECKING:
    from mrcps.mrc.system import MRCStepRecord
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
#: metric → (event name, marker colour): the events marked on the arena and the plot
EVENTS = {
    "rats_caught": ("rat caught", (230, 160, 0)),
    "rats_grasped": ("rat grasped", (230, 160, 0)),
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
_EVENT_COLUMNS = [METRICS.index(k) for k in EVENTS]
_EVENT_NAMES = list(EVENTS)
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
    """An observer that turns each step's metric changes into :class:`Event` records.

    Example:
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
        self._before: np.ndarray | None = None

    def __call__(self, sim: Simulation, record: StepRecord) -> None:
        """Observe one step."""
        counts = sim.metrics.counts[:, _EVENT_COLUMNS]
        before = self._before if self._before is not None else np.zeros_like(counts)
        delta = counts - before
        if delta.any():
            b = sim.bodies
            for row, col in zip(*np.nonzero(delta), strict=True):
                r, c = int(row), int(col)
                event = Event(sim.step_index, r + 1, _EVENT_NAMES[c], float(b.x[r]), float(b.y[r]))
                self.events.extend([event] * int(delta[r, c]))
        self._before = counts.copy()


# --- the list, decoded -----------------------------------------------------------------------


def decode_list(sim: Simulation, messages: Sequence[str]) -> list[tuple[str, list[tuple[str, str]]]]:
    """The messages grouped by segment, each with what it says: ``[(segment, [(message, meaning), …]), …]``.

    Segments come in list order (global, then each robot's external, internal, control and
    posted-global segments). Camera messages read as the occupant and its range, control
    messages as the robot's command (through its codebook), addressed messages as their
    addressee and content.
    """
    layout = sim.layout
    groups: dict[str, list[tuple[str, str]]] = {}
    for m in messages:
        try:
            d = layout.decode(m)
        except MrcpsError:
            groups.setdefault("?", []).append((m, "in no segment"))
            continue
        name = "global" if d.robot is None else f"robot{d.robot}.{d.kind}"
        groups.setdefault(name, []).append((m, _meaning(sim, d.robot, d.kind, d.payload, d.addressee)))
    return list(groups.items())


def _meaning(sim: Simulation, robot: int | None, kind: str, payload: str, addressee: int | None) -> str:
    if kind == "external" and len(payload) >= 3:
        image = decode_image(payload[:3])
        return f"{image['object']}, {image['range']}"
    if kind == "control" and robot is not None:
        command = sim.mrc.codebooks[robot - 1].command(payload)
        return str(command) if command is not None else "(no command)"
    if kind in ("global", "posted-global") and addressee is not None:
        content = payload[sim.layout.primary_bits :]
        to = "supervisor" if kind == "posted-global" and addressee == 0 else f"robot {addressee}"
        if kind == "global" and addressee == 0:
            to = "all"
        return f"to {to}: {content}" if content else f"to {to}"
    return payload


# --- the arena -------------------------------------------------------------------------------


class _Canvas:
    """World coordinates → pixels for an arena drawn ``size`` pixels across its longer side."""

    def __init__(self, sim: Simulation, size: int, origin: tuple[int, int] = (0, 0)) -> None:
        cfg = sim.cfg
        self.scale = size / max(cfg.width, cfg.height)
        self.w, self.h = int(cfg.width * self.scale), int(cfg.height * self.scale)
        self.ox, self.oy = origin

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
    image_mod, draw_mod = _pil()
    c = _Canvas(sim, size)
    img = image_mod.new("RGB", (c.w, c.h), (255, 255, 255))
    _draw_arena(draw_mod.Draw(img, "RGBA"), sim, c, trails, events, recent)
    return img


def _draw_arena(d: Any, sim: Simulation, c: _Canvas, trails: bool | int, events: Sequence[Event], recent: int) -> None:
    cfg, pt = sim.cfg, c.pt
    gx, gy = cfg.grid
    if sim.locks is not None:
        for q, holder in sim.locks.holders().items():
            col, row = q % gx, q // gx
            x0, y0 = pt(col * cfg.width / gx, (row + 1) * cfg.height / gy)
            x1, y1 = pt((col + 1) * cfg.width / gx, row * cfg.height / gy)
            d.rectangle([x0, y0, x1, y1], fill=(*robot_colour(holder), 35))
    for i in range(1, gx):
        d.line([pt(i * cfg.width / gx, 0), pt(i * cfg.width / gx, cfg.height)], fill=(200, 200, 200))
    for i in range(1, gy):
        d.line([pt(0, i * cfg.height / gy), pt(cfg.width, i * cfg.height / gy)], fill=(200, 200, 200))
    robots = list(zip(sim.bodies, sim.mrc.robots, strict=True))
    snapshots = sim.bodies.snapshots
    keep = len(snapshots) if trails is True else int(trails)
    for body, robot in robots:
        colour, st = robot_colour(body.index), robot.state
        cx, cy = pt(body.x, body.y)
        rr = cfg.vision_range * c.scale
        start, end = -(st.heading + cfg.cone_half_angle), -(st.heading - cfg.cone_half_angle)
        d.pieslice([cx - rr, cy - rr, cx + rr, cy + rr], start, end, fill=(*colour, 28))
        if keep > 1 and len(snapshots) > 1:
            i = body.index - 1
            path = [pt(float(s[i, 0]), float(s[i, 1])) for s in snapshots[-keep:]]
            d.line(path, fill=(*colour, 140), width=2 if trails is not True else 1)
    for o in sim.occupants:
        x, y = pt(o.x, o.y)
        r = max(2.0, o.radius * c.scale)
        d.ellipse([x - r, y - r, x + r, y + r], fill=COLOURS[o.kind])
        if o.kind == "elephant" and len(sim.physics.elephants) == 1:
            tx = min(max(x - 14, c.ox + 2), c.ox + c.w - 32)
            ty = y + r + 1 if y + r + 14 <= c.oy + c.h else y - r - 13
            d.text((tx, ty), "Clyde", fill=_GREY, font=_font(10))
    log = sim.camera_log
    for body, _robot in robots:
        colour = robot_colour(body.index)
        for _message, seen in log.get(body.index, []):
            x, y = pt(seen.occupant.x, seen.occupant.y)
            r = max(2.0, seen.occupant.radius * c.scale) + 3
            d.ellipse([x - r, y - r, x + r, y + r], outline=colour, width=2)
    _draw_events(d, c, events, sim.step_index, recent)
    for body, robot in robots:
        colour = robot_colour(body.index)
        x, y = pt(body.x, body.y)
        r = max(3.0, body.radius * c.scale)
        d.ellipse([x - r, y - r, x + r, y + r], fill=colour, outline=(0, 0, 0))
        hx = x + 2 * r * math.cos(math.radians(robot.state.heading))
        hy = y - 2 * r * math.sin(math.radians(robot.state.heading))
        d.line([(x, y), (hx, hy)], fill=(0, 0, 0), width=2)
    d.rectangle([c.ox, c.oy, c.ox + c.w - 1, c.oy + c.h - 1], outline=(0, 0, 0))


def _draw_events(d: Any, c: _Canvas, events: Sequence[Event], now: int, recent: int) -> None:
    """Old events as small marks; the last ``recent`` steps' as rings with their name."""
    for e in events:
        x, y = c.pt(e.x, e.y)
        colour = EVENTS[e.kind][1]
        age = now - e.step
        if age < recent:
            r = 8 + 10 * age / max(1, recent)
            fade = int(255 * (1 - 0.7 * age / max(1, recent)))
            d.ellipse([x - r, y - r, x + r, y + r], outline=(*colour, fade), width=3)
            label, font = EVENT_LABELS[e.kind], _font(11)
            width = d.textlength(label, font=font)
            tx = min(max(x - width / 2, c.ox + 2), c.ox + c.w - 2 - width)
            ty = y - r - 15 if y - r - 15 >= c.oy + 2 else y + r + 2  # above the ring, or below at the top
            d.text((tx, ty), label, fill=(*colour, fade), font=font)
        else:
            _mark(d, e.kind, x, y, 3.5, (*colour, 200))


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


def _draw_key(d: Any, x: int, y: int) -> None:
    """One line naming the occupants' colours."""
    for kind, colour in COLOURS.items():
        d.ellipse([x, y + 3, x + 8, y + 11], fill=colour)
        name = "Clyde" if kind == "elephant" else kind
        d.text((x + 11, y), name, fill=_GREY, font=_font(11))
        x += 20 + 7 * len(name)


# --- the heads-up display --------------------------------------------------------------------

_LINE = 14


class _Panel:
    """Lines of text down a column, cut off (with a note) when the column is full."""

    def __init__(self, d: Any, x: int, y: int, width: int, bottom: int) -> None:
        self.d, self.x, self.y, self.width, self.bottom = d, x, y, width, bottom
        self.font, self.bold = _font(11), _font(12)

    def room(self, lines: int = 1) -> bool:
        return self.y + lines * _LINE <= self.bottom

    def line(self, text: str, fill: tuple[int, int, int] = _INK, indent: int = 0, *, bold: bool = False) -> bool:
        if not self.room():
            return False
        chars = max(4, (self.width - indent) // 7)
        text = text if len(text) <= chars else text[: chars - 1] + "…"
        self.d.text((self.x + indent, self.y), text, fill=fill, font=self.bold if bold else self.font)
        self.y += _LINE
        return True

    def rule(self) -> None:
        if self.room(2):
            self.d.line([(self.x, self.y + 4), (self.x + self.width, self.y + 4)], fill=(200, 200, 200))
            self.y += 9


def _draw_hud(
    d: Any, sim: Simulation, record: MRCStepRecord, p: _Panel, events: Sequence[Event], total: int | None
) -> None:
    metrics = sim.metrics.totals()
    p.line(f"{sim.scenario.name} · seed {sim.seed}", bold=True)
    p.line(f"step {record.step}" + (f" / {total}" if total is not None else ""), bold=True)
    p.line(f"rats caught {metrics['rats_caught'] + metrics['rats_grasped']} · Clyde contacts "
           f"{metrics['elephant_contacts']}", _GREY)  # fmt: skip
    p.rule()
    shown = record.robots[:8]
    for step in shown:
        st = sim.mrc.robots[step.index - 1].state
        state = "halted" if st.motion is None else st.motion
        p.line(f"robot {step.index} {step.name} · {state} · heading {st.heading:.0f}°", robot_colour(step.index))
        p.line("commands: " + (", ".join(step.commands) or "—"), _INK, 14)
    if len(record.robots) > len(shown):
        p.line(f"(+{len(record.robots) - len(shown)} more robots)", _GREY)
    p.rule()
    messages = record.messages
    p.line(f"message list ({len(messages)})", bold=True)
    budget = (p.bottom - p.y - 4 * _LINE - 9) // _LINE  # leave room for the events
    for text, colour, indent in _list_lines(sim, messages, budget, compact=len(record.robots) > 1):
        p.line(text, colour, indent)
    p.rule()
    p.line("events", bold=True)
    for e in events[-3:][::-1]:
        p.line(f"step {e.step}: {e.name} (robot {e.robot})", EVENTS[e.kind][1], 14)
    if not events:
        p.line("none yet", _GREY, 14)


def _list_lines(
    sim: Simulation, messages: Sequence[str], budget: int, *, compact: bool
) -> list[tuple[str, tuple[int, int, int], int]]:
    """The decoded list as at most ``budget`` lines: a heading per segment and its messages (or, ``compact``, one line
    per segment), ending with how many messages did not fit."""
    if not messages:
        return [("(empty: nothing fires)", _GREY, 14)]
    lines: list[tuple[str, tuple[int, int, int], int]] = []
    shown = 0
    for segment, rows in decode_list(sim, messages):
        if compact:
            block = [(f"{segment} ({len(rows)}): " + "; ".join(m for _, m in rows), _INK, 0)]
        else:
            keep = rows if len(rows) <= 4 else rows[:3]
            block = [(segment, _GREY, 0)] + [(f"{bits}  {meaning}", _INK, 14) for bits, meaning in keep]
            if len(keep) < len(rows):
                block.append((f"+{len(rows) - len(keep)} more", _GREY, 14))
        last = shown + len(rows) == len(messages)
        room = budget - len(lines) - (0 if last else 1)  # keep a line to say what did not fit
        if len(block) > room:
            room = budget - len(lines) - 1
            if room >= 2 and not compact:  # the segment's first messages
                lines += block[:room]
                shown += room - 1
            break
        lines += block
        shown += len(rows)
    if shown < len(messages):
        lines.append((f"… {len(messages) - shown} more messages", _GREY, 0))
    return lines


class Animator:
    """Collects a frame every ``every`` steps (an observer of a :class:`Simulation`) and writes a GIF.

    Each frame is the arena (``size`` pixels across, the robots' last 60 steps as a trail) with
    a heads-up display beside it (``panel`` pixels wide). A frame is drawn as its step is
    observed; events between frames are kept and marked on later frames.

    Args:
        every: a frame every this many steps.
        size: the arena's size in pixels.
        steps: the run's length, shown as ``step t / steps``.
        panel: the display's width in pixels (0: no display).

    Raises:
        ConfigError: Pillow is not installed.
    """

    def __init__(self, every: int = 1, size: int = 400, *, steps: int | None = None, panel: int = 330) -> None:
        _pil()
        self.every = max(1, every)
        self.size = size
        self.steps = steps
        self.panel = panel
        self.frames: list[Any] = []
        self.log = EventLog()

    def __call__(self, sim: Simulation, record: StepRecord) -> None:
        """Observe one step."""
        self.log(sim, record)
        if sim.step_index % self.every == 0:
            self.frames.append(self.frame(sim, record))

    def frame(self, sim: Simulation, record: StepRecord) -> Any:
        """This step's picture: the arena and, beside it, the heads-up display."""
        from mrcps.mrc.system import MRCStepRecord

        image_mod, draw_mod = _pil()
        c = _Canvas(sim, self.size, (0, 0))
        height = max(c.h, 380 if self.panel else 0)
        img = image_mod.new("RGB", (c.w + self.panel, height), (255, 255, 255))
        d = draw_mod.Draw(img, "RGBA")
        _draw_arena(d, sim, c, 60, self.log.events, 6 * self.every)
        if self.panel:
            d.rectangle([c.w, 0, c.w + self.panel, height], fill=(250, 250, 248))
            d.line([(c.w, 0), (c.w, height)], fill=(0, 0, 0))
            if isinstance(record, MRCStepRecord):
                panel = _Panel(d, c.w + 10, 8, self.panel - 18, height - 24)  # the key below
                _draw_hud(d, sim, record, panel, self.log.events, self.steps)
            _draw_key(d, c.w + 10, height - 20)
        return img

    def save(self, path: str | Path, fps: int = 12) -> Path:
        """Write the frames as an animated GIF (the last frame held for two seconds).

        Raises:
            ConfigError: no frames were collected.
        """
        if not self.frames:
            raise ConfigError("no frames to write")
        path = Path(path)
        first, *rest = self.frames
        duration = [int(1000 / fps)] * len(self.frames)
        duration[-1] = 2000
        first.save(path, save_all=True, append_images=rest, duration=duration, loop=0, optimize=False)
        return path


# --- the trajectory plot ---------------------------------------------------------------------


class TrajectoryPlot:
    """An observer that records a run's occupants and events, and draws its trajectory plot (matplotlib).

    The robots' paths come from the simulation's trails; the occupants' paths are recorded
    here every step (for up to :data:`PATH_LIMIT` occupants), broken where a caught rat
    reappears elsewhere.

    Raises:
        ConfigError: matplotlib is not installed.
    """

    def __init__(self) -> None:
        _matplotlib()
        self.log = EventLog()
        self._x: list[np.ndarray] = []
        self._y: list[np.ndarray] = []

    def __call__(self, sim: Simulation, record: StepRecord) -> None:
        """Observe one step."""
        self.log(sim, record)
        o = sim.occupants
        if len(o) <= PATH_LIMIT:
            self._x.append(o.x.copy())
            self._y.append(o.y.copy())

    def save(self, sim: Simulation, path: str | Path, *, dpi: int = 110) -> Path:
        """Draw the plot of the run so far as a PNG at ``path``."""
        figure = _matplotlib()
        cfg = sim.cfg
        fig = figure(figsize=(8.6, 7.0), layout="constrained")
        ax = fig.add_subplot()
        ax.set_xlim(0, cfg.width)
        ax.set_ylim(0, cfg.height)
        ax.set_aspect("equal")
        ax.set_xlabel("x (world units)")
        ax.set_ylabel("y (world units)")
        ax.set_title(f"{sim.scenario.name}, seed {sim.seed}, {sim.step_index} steps")
        gx, gy = cfg.grid
        for i in range(1, gx):
            ax.axvline(i * cfg.width / gx, color="0.75", lw=0.8, ls="--", zorder=0)
        for i in range(1, gy):
            ax.axhline(i * cfg.height / gy, color="0.75", lw=0.8, ls="--", zorder=0)
        self._occupant_paths(ax, sim)
        self._robot_paths(ax, sim)
        self._events(ax)
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize="small", frameon=False)
        path = Path(path)
        fig.savefig(path, dpi=dpi)
        return path

    def _occupant_paths(self, ax: Any, sim: Simulation) -> None:
        if not self._x:
            return
        xs, ys = np.stack(self._x), np.stack(self._y)  # (steps, occupants)
        kinds = sim.occupants.kind
        from mrcps.sim.world import KINDS

        jump = 4 * max(sim.cfg.rat_flee_speed, sim.cfg.stroll_speed, sim.cfg.elephant_speed, 1.0)
        for k, kind in enumerate(KINDS):
            ids = np.flatnonzero(kinds == k)
            colour = tuple(v / 255 for v in COLOURS[kind])
            alpha, lw = (0.45, 1.6) if kind == "elephant" else (0.18, 0.8)
            for n, i in enumerate(ids.tolist()):
                x, y = xs[:, i].astype(float), ys[:, i].astype(float)
                breaks = np.flatnonzero(np.hypot(np.diff(x), np.diff(y)) > jump) + 1
                x, y = np.insert(x, breaks, np.nan), np.insert(y, breaks, np.nan)
                label = ("Clyde (path)" if kind == "elephant" else f"{kind}s (paths)") if n == 0 else None
                ax.plot(x, y, color=colour, alpha=alpha, lw=lw, label=label, zorder=1)
            if len(ids):
                size = 60 if kind == "elephant" else 10
                ax.scatter(sim.occupants.x[ids], sim.occupants.y[ids], s=size, color=colour, alpha=0.7, zorder=2)

    def _robot_paths(self, ax: Any, sim: Simulation) -> None:
        snaps = sim.bodies.snapshots
        if not snaps:
            return
        trail = np.stack(snaps)  # (steps, robots, 2)
        for j in range(trail.shape[1]):
            colour = tuple(v / 255 for v in robot_colour(j + 1))
            name = sim.mrc.specs[j].name
            label = f"robot {j + 1} ({name})" if j < 8 else None
            ax.plot(trail[:, j, 0], trail[:, j, 1], color=colour, lw=1.6, label=label, zorder=3)
            ax.plot(*trail[0, j], "o", ms=8, mfc="white", mec=colour, mew=2, zorder=4)
            ax.plot(*trail[-1, j], "s", ms=8, color=colour, mec="black", mew=0.8, zorder=4)
        ax.plot([], [], "o", ms=8, mfc="white", mec="0.3", mew=2, ls="none", label="start")
        ax.plot([], [], "s", ms=8, color="0.3", ls="none", label="end")

    def _events(self, ax: Any) -> None:
        style = {"rats": ("*", 13), "elephant_contacts": ("X", 10), "robot_collisions": ("P", 10)}
        for kind, (name, colour) in EVENTS.items():
            pts = [(e.x, e.y) for e in self.log.events if e.kind == kind]
            if not pts:
                continue
            marker, size = style["rats" if kind.startswith("rats") else kind]
            x, y = zip(*pts, strict=True)
            c = tuple(v / 255 for v in colour)
            label = f"{name} ({len(pts)})"
            ax.plot(x, y, marker, ms=size, color=c, mec="black", mew=0.6, ls="none", label=label, zorder=5)


def save_trajectories(sim: Simulation, path: str | Path, plot: TrajectoryPlot | None = None) -> Path:
    """The trajectory plot of ``sim``'s run as a PNG (events and occupants' paths need ``plot`` to have observed it).

    Raises:
        ConfigError: matplotlib is not installed.
    """
    return (plot or TrajectoryPlot()).save(sim, path)


# --- SHOW R ----------------------------------------------------------------------------------


def show_view(sim: Simulation, robot: int, path: str | Path, size: int = 320) -> Path:
    """SHOW R: robot ``robot``'s vision-cone view as a PNG (outside the cone dimmed)."""
    image_mod, draw_mod = _pil()
    cfg = sim.cfg
    full = draw_world(sim, 800, trails=False)
    scale = 800 / max(cfg.width, cfg.height)
    h = int(cfg.height * scale)
    body, st = sim.bodies[robot - 1], sim.mrc.robots[robot - 1].state
    cx, cy = body.x * scale, h - body.y * scale
    rr = cfg.vision_range * scale
    mask = image_mod.new("L", full.size, 90)
    md = draw_mod.Draw(mask)
    md.pieslice(
        [cx - rr, cy - rr, cx + rr, cy + rr],
        -(st.heading + cfg.cone_half_angle),
        -(st.heading - cfg.cone_half_angle),
        fill=255,
    )
    dim = image_mod.new("RGB", full.size, (255, 255, 255))
    view = image_mod.composite(full, image_mod.blend(dim, full, 0.25), mask)
    box = (int(max(0, cx - rr)), int(max(0, cy - rr)), int(min(full.size[0], cx + rr)), int(min(full.size[1], cy + rr)))
    view = view.crop(box).resize((size, size))
    path = Path(path)
    view.save(path)
    return path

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

The arena is drawn by :mod:`mrcps.sim.drawing`, the heads-up display by :mod:`mrcps.sim.hud`;
this module re-exports their public names.

Needs the ``render`` extra (``pip install 'mrcps[render]'``: Pillow, matplotlib); without it
the constructors and functions raise :class:`~mrcps.errors.ConfigError` saying so in one line.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from mrcps.errors import ConfigError
from mrcps.sim.drawing import (
    COLOURS,
    EVENT_LABELS,
    EVENTS,
    INK,
    KEY_EVENTS,
    KEY_LINE,
    PATH_LIMIT,
    ROBOTS,
    Canvas,
    Event,
    Trail,
    draw_arena,
    draw_key,
    draw_scale_bar,
    draw_world,
    mono_font,
    nice_length,
    require_matplotlib,
    require_pil,
    robot_colour,
)
from mrcps.sim.hud import Panel, decode_list, draw_hud, segments, stride_text, wrap

if TYPE_CHECKING:
    from mrcps.sim.simulation import Simulation
    from mrcps.trace import StepRecord

__all__ = [
    "COLOURS",
    "EVENTS",
    "EVENT_LABELS",
    "KEY_EVENTS",
    "ROBOTS",
    "Animator",
    "Event",
    "EventLog",
    "TrajectoryPlot",
    "decode_list",
    "draw_world",
    "nice_length",
    "robot_colour",
    "save_trajectories",
    "segments",
    "show_view",
    "stride_text",
    "wrap",
]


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
        require_pil()
        self.every = max(1, every)
        self.size = size
        self.steps = steps
        self.panel = panel
        self.start = start
        self.frames: list[Any] = []
        self.log = EventLog()
        self.head: dict[str, Any] | None = None
        self._trail = Trail(self.TRAIL)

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
        image_mod, draw_mod = require_pil()
        c = Canvas(self.head["arena"], self.size, (0, 0))
        height = max(c.h, 380 if self.panel else 0)
        img = image_mod.new("RGB", (c.w + self.panel, height), (255, 255, 255))
        d = draw_mod.Draw(img, "RGBA")
        draw_arena(d, self.head, line, c, self._trail.points, self.log.events, 6 * self.every)
        if self.panel:
            d.rectangle([c.w, 0, c.w + self.panel, height], fill=(250, 250, 248))
            d.line([(c.w, 0), (c.w, height)], fill=(0, 0, 0))
            if "robots" in line:
                panel = Panel(d, c.w + 10, 8, self.panel - 18, height - 24 - KEY_LINE)  # the key below
                draw_hud(d, self.head, line, panel, self.log.events, self.steps, self.every)
            draw_key(d, c.w + 10, height - 20 - KEY_LINE, robots=len(self.head["names"]))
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
        require_matplotlib()
        self.log = EventLog()
        self.head: dict[str, Any] | None = None
        self.robots = Trail()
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

    image_mod, draw_mod = require_pil()
    if not 1 <= robot <= sim.n:
        raise ConfigError(f"SHOW {robot}: no such robot (robots are 1..{sim.n})")
    head, cfg = header(sim), sim.cfg
    body, st = sim.bodies[robot - 1], sim.mrc.robots[robot - 1].state
    scale = size / (2 * cfg.vision_range)
    arena_px = scale * max(cfg.width, cfg.height)
    origin = (size / 2 - body.x * scale, size / 2 - (cfg.height - body.y) * scale)
    c = Canvas(head["arena"], arena_px, origin, view=(0, 0, size, size))
    full = image_mod.new("RGB", (size, size), (200, 200, 200))
    d = draw_mod.Draw(full, "RGBA")
    d.rectangle([c.ox, c.oy, c.ox + c.w, c.oy + c.h], fill=(255, 255, 255))
    line = {"step": sim.step_index, "world": world_json(sim)}
    draw_arena(d, head, line, c, [], (), 0, scale_bar=False)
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
        od.text((6, y), text, fill=robot_colour(robot) if k == 0 else INK, font=mono_font(12 if k == 0 else 11))
        y += 14
    draw_scale_bar(od, 10, size + band - 8, scale, 2 * cfg.vision_range)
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

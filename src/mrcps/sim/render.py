"""Pictures of the world: frames, animations, trajectory plots and SHOW R views (Pillow).

Needs the ``render`` extra (``pip install 'mrcps[render]'``); without it the functions
raise :class:`~mrcps.errors.ConfigError` saying so.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mrcps.errors import ConfigError

if TYPE_CHECKING:
    from mrcps.sim.simulation import Simulation

__all__ = ["Animator", "draw_world", "save_trajectories", "show_view"]

COLOURS = {"human": (40, 90, 200), "duck": (230, 190, 20), "rat": (120, 70, 30), "elephant": (120, 120, 120)}
ROBOTS = [(220, 40, 40), (30, 160, 60), (150, 40, 200), (240, 120, 0), (0, 160, 170), (200, 0, 120)]


def _pil() -> Any:
    try:
        from PIL import Image, ImageDraw
    except ImportError:
        raise ConfigError("rendering needs Pillow: pip install 'mrcps[render]'") from None
    return Image, ImageDraw


def robot_colour(index: int) -> tuple[int, int, int]:
    """A distinct colour per robot."""
    return ROBOTS[(index - 1) % len(ROBOTS)]


def draw_world(sim: Simulation, size: int = 480, *, trails: bool = True) -> Any:
    """The arena now: quadrants (tinted by lock holder), occupants, robots with vision cones."""
    image_mod, draw_mod = _pil()
    cfg = sim.cfg
    scale = size / max(cfg.width, cfg.height)
    w, h = int(cfg.width * scale), int(cfg.height * scale)
    img = image_mod.new("RGB", (w, h), (255, 255, 255))
    d = draw_mod.Draw(img, "RGBA")

    def pt(x: float, y: float) -> tuple[float, float]:
        return x * scale, h - y * scale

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
    for body, robot in zip(sim.bodies, sim.mrc.robots, strict=True):
        colour = robot_colour(body.index)
        st = robot.state
        cx, cy = pt(body.x, body.y)
        rr = cfg.vision_range * scale
        start, end = -(st.heading + cfg.cone_half_angle), -(st.heading - cfg.cone_half_angle)
        d.pieslice([cx - rr, cy - rr, cx + rr, cy + rr], start, end, fill=(*colour, 28))
        if trails and len(body.trail) > 1:
            d.line([pt(x, y) for x, y in body.trail], fill=(*colour, 120), width=1)
    for o in sim.occupants:
        x, y = pt(o.x, o.y)
        r = max(2.0, o.radius * scale)
        d.ellipse([x - r, y - r, x + r, y + r], fill=COLOURS[o.kind])
    for body, robot in zip(sim.bodies, sim.mrc.robots, strict=True):
        colour = robot_colour(body.index)
        x, y = pt(body.x, body.y)
        r = max(3.0, body.radius * scale)
        d.ellipse([x - r, y - r, x + r, y + r], fill=colour, outline=(0, 0, 0))
        hx = x + 2 * r * math.cos(math.radians(robot.state.heading))
        hy = y - 2 * r * math.sin(math.radians(robot.state.heading))
        d.line([(x, y), (hx, hy)], fill=(0, 0, 0), width=2)
    d.rectangle([0, 0, w - 1, h - 1], outline=(0, 0, 0))
    return img


class Animator:
    """Collects a frame every ``every`` steps (an observer of a :class:`Simulation`)."""

    def __init__(self, every: int = 1, size: int = 360) -> None:
        self.every = max(1, every)
        self.size = size
        self.frames: list[Any] = []

    def __call__(self, sim: Simulation, record: object) -> None:
        """Observe one step."""
        if sim.step_index % self.every == 0:
            self.frames.append(draw_world(sim, self.size, trails=False))

    def save(self, path: str | Path, fps: int = 12) -> Path:
        """Write the frames as an animated GIF.

        Raises:
            ConfigError: no frames were collected.
        """
        if not self.frames:
            raise ConfigError("no frames to write")
        path = Path(path)
        first, *rest = self.frames
        first.save(path, save_all=True, append_images=rest, duration=int(1000 / fps), loop=0, optimize=False)
        return path


def save_trajectories(sim: Simulation, path: str | Path, size: int = 600) -> Path:
    """A PNG of every robot's whole path over the run, on the final scene, with a legend below."""
    image_mod, draw_mod = _pil()
    world = draw_world(sim, size, trails=True)
    rows = len(sim.bodies) + len(COLOURS)
    img = image_mod.new("RGB", (world.width, world.height + 14 * ((rows + 2) // 3) + 8), (255, 255, 255))
    img.paste(world, (0, 0))
    d = draw_mod.Draw(img)
    entries = [(robot_colour(b.index), f"robot {b.index} ({sim.mrc.specs[b.index - 1].name})") for b in sim.bodies]
    entries += [(c, k) for k, c in COLOURS.items()]
    for n, (colour, text) in enumerate(entries):
        x, y = 6 + (n % 3) * (world.width // 3), world.height + 6 + 14 * (n // 3)
        d.ellipse([x, y + 2, x + 8, y + 10], fill=colour)
        d.text((x + 12, y), text, fill=(0, 0, 0))
    path = Path(path)
    img.save(path)
    return path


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

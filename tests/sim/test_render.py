"""Pictures: the GIF with its heads-up display, the trajectory plot, the list decoded by segment."""

from __future__ import annotations

import itertools
import sys

import pytest

pytest.importorskip("PIL")
from PIL import Image, ImageChops

from mrcps.cli import main
from mrcps.errors import ConfigError
from mrcps.mrc.commands import Command, RobotCommand
from mrcps.sim.render import Animator, EventLog, TrajectoryPlot, decode_list, draw_world
from mrcps.sim.scenario import load_scenario
from mrcps.sim.simulation import Simulation


def test_the_animation_has_one_frame_per_step_of_the_expected_size(tmp_path) -> None:  # type: ignore[no-untyped-def]
    sim = Simulation(load_scenario("clyde"), seed=0)
    animator = Animator(every=2, size=200, steps=8, panel=300)
    sim.observers.append(animator)
    for _ in sim.run(8):
        pass
    path = animator.save(tmp_path / "run.gif")
    with Image.open(path) as gif:
        assert gif.n_frames == 5  # steps 0, 2, 4, 6, 8
        assert gif.size == (200 + 300, 380)
        gif.seek(0)
        first = gif.convert("RGB")
        gif.seek(gif.n_frames - 1)
        last = gif.convert("RGB")
    assert ImageChops.difference(first, last).getbbox() is not None  # the step number at least changed


def test_the_display_changes_with_the_step_and_the_arena_with_the_world() -> None:
    sim = Simulation(load_scenario("clyde"), seed=1)
    animator = Animator(size=160)
    sim.observers.append(animator)
    for _ in sim.run(6):
        pass
    arena = [f.crop((0, 0, 160, 160)) for f in animator.frames]
    panel = [f.crop((160, 0, f.width, f.height)) for f in animator.frames]
    assert ImageChops.difference(arena[0], arena[-1]).getbbox() is not None  # occupants moved
    assert all(ImageChops.difference(a, b).getbbox() is not None for a, b in itertools.pairwise(panel))


def test_no_display_leaves_the_arena_alone() -> None:
    sim = Simulation(load_scenario("clyde"), seed=0)
    animator = Animator(size=120, panel=0)
    sim.observers.append(animator)
    next(iter(sim.run(0)))
    assert animator.frames[0].size == (120, 120)
    assert draw_world(sim, 120).size == (120, 120)


def test_events_follow_the_metrics() -> None:
    sim = Simulation(load_scenario("clyde"), seed=0)
    log = EventLog()
    sim.observers.append(log)
    for _ in sim.run(120):
        pass
    m = sim.metrics_json()
    assert sum(e.kind == "rats_caught" for e in log.events) == m["rats_caught"] > 0
    assert sum(e.kind == "elephant_contacts" for e in log.events) == m["elephant_contacts"]
    assert all(0 <= e.x <= sim.cfg.width and 0 <= e.y <= sim.cfg.height for e in log.events)
    assert [e.step for e in log.events] == sorted(e.step for e in log.events)


def test_the_list_is_decoded_by_segment() -> None:
    sim = Simulation(load_scenario("clyde"), seed=0)
    layout, book = sim.layout, sim.mrc.codebooks[0]
    align = layout.encode(1, "control", book.code(RobotCommand(Command.ALIGN)))
    rat_far = layout.encode_padded(1, "external", "111")
    human_close = layout.encode_padded(1, "external", "000")
    groups = dict(decode_list(sim, sorted([align, rat_far, human_close])))
    assert groups["robot1.external"] == [(human_close, "human, close"), (rat_far, "rat, far")]
    assert groups["robot1.control"] == [(align, "ALIGN")]


def test_the_trajectory_plot_is_a_png_of_the_expected_size(tmp_path) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("matplotlib")
    sim = Simulation(load_scenario("fleet"), seed=0)
    plot = TrajectoryPlot()
    sim.observers.append(plot)
    for _ in sim.run(10):
        pass
    path = plot.save(tmp_path / "traj.png", dpi=50)
    with Image.open(path) as png:
        assert png.format == "PNG"
        assert png.size == (430, 350)  # 8.6 x 7.0 inches at 50 dpi
        png.load()


def test_make_demo_writes_both_pictures(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("matplotlib")
    gif, png = tmp_path / "clyde.gif", tmp_path / "clyde-trajectories.png"
    assert main(["sim", "clyde", "--steps", "12", "--render", str(gif), "--plot", str(png)]) == 0
    capsys.readouterr()
    with Image.open(gif) as g:
        assert g.n_frames == 13
    with Image.open(png) as p:
        assert p.format == "PNG"


def test_without_matplotlib_the_plot_is_one_clear_error(monkeypatch, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setitem(sys.modules, "matplotlib.figure", None)
    with pytest.raises(ConfigError, match="matplotlib"):
        TrajectoryPlot()
    assert main(["sim", "clyde", "--steps", "3", "--plot", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'mrcps[render]'" in err
    assert not (tmp_path / "x.png").exists()


def test_without_pillow_the_animation_is_one_clear_error(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setitem(sys.modules, "PIL", None)
    with pytest.raises(ConfigError, match="Pillow"):
        Animator()


def test_the_display_says_how_many_messages_did_not_fit() -> None:
    from mrcps.sim.hud import list_lines
    from mrcps.sim.tracefile import decode_list as decoded

    sim = Simulation(load_scenario("clyde"), seed=0)
    layout = sim.layout
    messages = decoded(
        sim, sorted(layout.encode_padded(1, "external", p) for p in ("000", "001", "010", "011", "110", "111"))
    )
    full = list_lines(messages, 20, compact=False)
    assert full[0][0] == "robot1.external" and len(full) == 5 and full[-1][0] == "+3 more"
    short = list_lines(messages, 3, compact=False)
    assert len(short) == 3 and short[-1][0] == "… 5 more messages"
    assert list_lines([], 5, compact=True)[0][0].startswith("(empty")
    (line,) = list_lines(messages[:2], 5, compact=True)
    assert line[0] == "robot1.external (2): human, close; human, far"


# --- issue 20: a demo worth watching (scale bar, the catch's colour, the stride, wrapping, SHOW R) ----


def _frame_at(name: str, seed: int, until: int, **kwargs):  # type: ignore[no-untyped-def]
    sim = Simulation(load_scenario(name), seed=seed)
    animator = Animator(**kwargs)
    sim.observers.append(animator)
    for _ in sim.run(until):
        pass
    return sim, animator


def _pixels(img, colour, box=None) -> int:  # type: ignore[no-untyped-def]
    import numpy as np

    region = np.asarray(img.crop(box) if box else img)
    return int((region == np.array(colour)).all(axis=-1).sum())


def test_a_rat_caught_is_marked_in_its_own_colour_and_named_in_the_key() -> None:
    from mrcps.sim.render import COLOURS, EVENTS, ROBOTS

    caught = EVENTS["rats_caught"][1]
    assert caught not in {*COLOURS.values(), *ROBOTS} and caught != EVENTS["rats_grasped"][1]
    _, animator = _frame_at("clyde", 0, 6, size=400, steps=6)  # seed 0 catches its first rat on step 6
    (event,) = animator.log.events
    assert (event.step, event.kind) == (6, "rats_caught")
    before, after = animator.frames[5], animator.frames[6]
    x, y = event.x * 4, 400 - event.y * 4
    ring = (int(x) - 30, int(y) - 30, int(x) + 30, int(y) + 30)
    assert _pixels(before.crop((0, 0, 400, 400)), caught) == 0
    assert _pixels(after, caught, ring) > 20  # the ring around the catch
    assert _pixels(before, caught, (400, 340, before.width, 400)) > 5  # the key's star, on every frame


def test_the_arena_has_a_scale_bar_of_a_round_length() -> None:
    from mrcps.sim.render import nice_length

    assert (nice_length(100), nice_length(60), nice_length(7), nice_length(1000)) == (20, 10, 1, 200)
    _, animator = _frame_at("clyde", 0, 0, size=400, panel=0)
    frame = animator.frames[0]
    bar = [frame.getpixel((x, 400 - 9)) for x in range(10, 10 + 80 + 1)]  # 20 units of 100 at 4 px a unit
    assert all(p == (20, 20, 20) for p in bar)
    assert frame.getpixel((10 + 80 + 6, 400 - 9)) != (20, 20, 20)


def test_the_animation_says_its_frame_stride(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from mrcps.sim.render import stride_text

    assert stride_text(1) == "a frame every step" and stride_text(5) == "a frame every 5 steps"
    _, every5 = _frame_at("clyde", 0, 10, every=5, size=200, steps=10)
    path = every5.save(tmp_path / "run.gif")
    with Image.open(path) as gif:
        assert gif.info["comment"] == b"clyde, seed 0: a frame every 5 steps from step 0"
    _, every1 = _frame_at("clyde", 0, 10, every=1, size=200, steps=10)
    a, b = every5.frames[-1], every1.frames[-1]  # the same step (10), drawn with two strides
    changed = ImageChops.difference(a.crop((200, 0, a.width, a.height)), b.crop((200, 0, b.width, b.height)))
    box = changed.getbbox()
    assert box is not None and box[3] <= 40  # the display differs in its step line only


def test_the_fleet_display_wraps_long_list_entries_instead_of_cutting_them() -> None:
    from PIL import ImageDraw

    from mrcps.sim.hud import Panel, list_lines, segments
    from mrcps.sim.tracefile import step_line

    sim = Simulation(load_scenario("fleet"), seed=0)
    lines = [step_line(sim, record) for record in sim.run(100)]
    line = max(lines, key=lambda ln: max((len(m) for _, rows in segments(ln["list"]) for m in rows), default=0))
    img = Image.new("RGB", (330, 400), "white")
    panel = Panel(ImageDraw.Draw(img), 10, 8, 312, 380)
    shown = list_lines(line["list"], 200, compact=True, panel=panel)
    assert not any("…" in text for text, _, _ in shown)
    assert all(indent + panel.d.textlength(text, font=panel.font) <= panel.width for text, _, indent in shown)
    entries, current = [], ""
    for text, _, indent in shown:  # a continuation hangs under its entry's start
        if indent == 0 and current:
            entries.append(current)
            current = text
        else:
            current = f"{current} {text}" if current else text
    entries.append(current)
    expected = [f"{seg} ({len(rows)}): " + "; ".join(m for _, m in rows) for seg, rows in segments(line["list"])]
    assert entries == expected and any(len(e) > panel.chars() for e in expected)
    few = list_lines(line["list"], 3, compact=True, panel=panel)
    assert len(shown) > 3 and len(few) <= 3
    assert few[-1][0].startswith("… ") and few[-1][0].endswith("more messages")  # what did not fit, counted


def test_show_r_is_centred_on_the_robot_by_a_wall_and_captioned(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import math

    from mrcps.sim.render import _show_caption, robot_colour, show_view

    sim = Simulation(load_scenario("clyde"), seed=0)
    for _ in sim.run(100):
        pass
    assert sim.bodies.x[0] < sim.cfg.robot_radius + 1  # by the left wall: the view is clipped by the arena
    path = show_view(sim, 1, tmp_path / "show.png", size=320)
    with Image.open(path) as png:
        view = png.convert("RGB")
    assert view.width == 320 and view.height > 320  # the caption band below the square view
    heading = math.radians(sim.mrc.robots[0].state.heading - 30)  # inside the cone, off the heading line
    px = (160 + 4 * math.cos(heading), 160 - 4 * math.sin(heading))
    assert view.getpixel((round(px[0]), round(px[1]))) == robot_colour(1)  # the robot at the centre, undistorted
    assert view.getpixel((5, 160)) != (255, 255, 255)  # beyond the wall: grey, not arena
    caption = _show_caption(sim, 1, sim.mrc.robots[0].state)
    assert caption[0] == "SHOW 1 · clyde-bot · step 100" and caption[1].startswith("heading ")
    assert _pixels(view, robot_colour(1), (0, 321, 320, 340)) > 10  # the caption's first line, in the robot's colour


def test_labels_stay_inside_the_part_of_the_arena_in_view() -> None:
    from mrcps.sim.drawing import Canvas

    arena = {"width": 100.0, "height": 100.0}
    whole = Canvas(arena, 400)
    assert whole.clamp(390, 30) == 400 - 2 - 30 and whole.clamp(-5, 30) == 2
    part = Canvas(arena, 800, (-300, -100), view=(0, 0, 320, 320))  # a SHOW R window into a larger drawing
    assert part.view == (0, 0, 320, 320) and part.clamp(310, 30) == 320 - 2 - 30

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
    from mrcps.sim.render import _list_lines
    from mrcps.sim.tracefile import decode_list as decoded

    sim = Simulation(load_scenario("clyde"), seed=0)
    layout = sim.layout
    messages = decoded(
        sim, sorted(layout.encode_padded(1, "external", p) for p in ("000", "001", "010", "011", "110", "111"))
    )
    full = _list_lines(messages, 20, compact=False)
    assert full[0][0] == "robot1.external" and len(full) == 5 and full[-1][0] == "+3 more"
    short = _list_lines(messages, 3, compact=False)
    assert len(short) == 3 and short[-1][0] == "… 5 more messages"
    assert _list_lines([], 5, compact=True)[0][0].startswith("(empty")
    (line,) = _list_lines(messages[:2], 5, compact=True)
    assert line[0] == "robot1.external (2): human, close; human, far"

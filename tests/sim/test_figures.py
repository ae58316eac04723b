"""Figures made with matplotlib: what they plot says so, PNG or SVG by extension, the numbers beside them as CSV."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

pytest.importorskip("matplotlib")

from conftest import run_cli

from mrcps.cli import main
from mrcps.errors import ConfigError
from mrcps.sim.figures import compare_bars, learning_curve, split_restarts, xcs_curve


def _svg_text(path: Path) -> str:
    text = path.read_text()
    assert text.lstrip().startswith("<?xml") and "<svg" in text
    return text


def test_the_learning_curve_draws_each_restart_and_its_validation_points(tmp_path: Path) -> None:
    curve = [float(v) for v in range(12)]  # 3 restarts x 4 episodes, joined as `train` returns them
    validation = [(0, 1.0), (4, 2.0), (0, 0.5), (4, 1.5), (0, 0.2), (4, 3.0)]
    curves, points = split_restarts(curve, validation, 3)
    assert [len(c) for c in curves] == [4, 4, 4] and [len(p) for p in points] == [2, 2, 2]
    svg = learning_curve(curve, tmp_path / "c.svg", restarts=3, validation=validation, scenario="fleet", csv=True)
    text = _svg_text(svg)
    assert "3 restarts × 4 episodes" in text and "80 episodes" not in text
    assert "restart 3: validation" in text and "payoff per episode" in text
    rows = list(csv.DictReader((tmp_path / "c.csv").read_text().splitlines()))
    assert len(rows) == 12 + 6 and {r["kind"] for r in rows} == {"train", "validation"}


def test_the_xcs_curve_names_its_measure(tmp_path: Path) -> None:
    perf = [(100, 0.5), (200, 0.75), (300, 0.9)]
    text = _svg_text(xcs_curve(perf, "steps", tmp_path / "w.svg", env="woods2", optimum=1.7))
    assert "steps to food" in text and "optimum (1.700)" in text
    text = _svg_text(xcs_curve(perf, "fraction correct", tmp_path / "x.svg", env="mux6", csv=True))
    assert "fraction correct" in text and "payoff per episode" not in text and "explore problems" in text
    assert (tmp_path / "x.csv").read_text().splitlines() == [
        "problems,fraction correct",
        "100,0.5",
        "200,0.75",
        "300,0.9",
    ]


def test_compare_draws_bars_with_error_bars_over_the_seeds(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    png = tmp_path / "bars.png"
    args = ["compare", "clyde", "clyde-random", "--seeds", "2", "--steps", "30", "--json", "--plot", str(png), "--csv"]
    assert main(args) == 0
    rows = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert png.read_bytes()[:4] == b"\x89PNG"
    table = list(csv.DictReader((tmp_path / "bars.csv").read_text().splitlines()))
    assert {r["scenario"] for r in table} == {"clyde", "clyde-random"}
    payoff = {r["scenario"]: float(r["std"]) for r in table if r["metric"] == "payoff"}
    assert payoff == {r["scenario"]: r["std"]["payoff"] for r in rows}
    text = _svg_text(compare_bars(rows, tmp_path / "bars.svg"))
    assert "error bars ±1 standard deviation" in text and "mean over 2 seeds" in text


@pytest.mark.parametrize("name", ["out.mp4", "out.gif"])
def test_a_figure_of_another_type_is_refused(tmp_path: Path, name: str) -> None:
    with pytest.raises(ConfigError, match=r"expected a \.png, \.svg, \.pdf file"):
        xcs_curve([(1, 0.0)], "reward", tmp_path / name)


def test_learn_and_xcs_refuse_an_unwritable_curve_before_the_run(capsys) -> None:  # type: ignore[no-untyped-def]
    for argv in (
        ["learn", "clyde", "--episodes", "1", "--curve", "/nonexistent/c.png"],
        ["xcs", "mux6", "--problems", "1", "--curve", "/nonexistent/c.png"],
    ):
        code, _, err = run_cli(capsys, *argv)
        assert code == 2
        assert err.count("\n") == 1 and "--curve" in err and "does not exist" in err
    assert not Path("/nonexistent").exists()


def test_xcs_draws_its_curve_with_matplotlib(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    svg = tmp_path / "x.svg"
    assert main(["xcs", "mux6", "--problems", "200", "--every", "100", "--curve", str(svg), "--csv"]) == 0
    capsys.readouterr()
    assert "XCS on mux6: fraction correct" in _svg_text(svg)
    assert (tmp_path / "x.csv").read_text().splitlines()[0] == "problems,fraction correct"


def test_the_trajectory_plot_has_a_scale_bar_and_names_the_catches_in_their_colour(tmp_path: Path) -> None:
    from mrcps.sim.render import EVENTS, TrajectoryPlot
    from mrcps.sim.scenario import load_scenario
    from mrcps.sim.simulation import Simulation

    sim = Simulation(load_scenario("clyde"), seed=0)
    plot = TrajectoryPlot()
    sim.observers.append(plot)
    for _ in sim.run(60):
        pass
    caught = sim.metrics_json()["rats_caught"]
    svg = _svg_text(plot.save(tmp_path / "paths.svg"))
    assert "<!-- 20 world units -->" in svg  # a round fifth of the 100-unit arena
    assert caught > 0 and f"<!-- rat caught ({caught}) -->" in svg
    assert "#" + "".join(f"{v:02x}" for v in EVENTS["rats_caught"][1]) in svg

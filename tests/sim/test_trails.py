"""A run keeps no per-step position snapshots unless asked (issue 21, item 4: ``mrcps sim fleet``
grew about 180 bytes a step keeping trajectory snapshots no output read). Counted, not measured."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from mrcps.cli import main
from mrcps.sim.scenario import load_scenario
from mrcps.sim.simulation import Simulation


def test_a_simulation_keeps_trails_only_when_asked() -> None:
    quiet, kept = Simulation(load_scenario("fleet"), seed=1), Simulation(load_scenario("fleet"), seed=1, trails=True)
    for _ in quiet.run(200):
        pass
    for _ in kept.run(200):
        pass
    assert len(quiet.bodies.snapshots) == 0
    assert len(kept.bodies.snapshots) == 201  # steps 0..200
    assert quiet.metrics_json() == kept.metrics_json()  # the same run either way


def test_mrcps_sim_fleet_keeps_no_snapshots_per_step(capsys: pytest.CaptureFixture[str]) -> None:
    from sim import judges

    judges.TRAILS_KEPT.clear()
    assert main(["sim", "fleet", "--steps", "300", "--judge", "sim.judges:count_trails"]) == 0
    capsys.readouterr()
    assert len(judges.TRAILS_KEPT) == 301
    assert max(judges.TRAILS_KEPT) == 0


def test_the_trajectory_plot_still_draws_every_step(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("matplotlib")
    from sim import judges

    judges.TRAILS_KEPT.clear()
    plot = tmp_path / "paths.png"
    argv = ["sim", "fleet", "--steps", "120", "--plot", str(plot), "--csv", "--judge", "sim.judges:count_trails"]
    assert main(argv) == 0
    capsys.readouterr()
    assert max(judges.TRAILS_KEPT) == 0  # the plot is drawn from the step lines, not from snapshots
    with plot.with_suffix(".csv").open(encoding="utf-8") as f:
        rows = list(csv.reader(f))
    assert len(rows) - 1 == 121 * 4  # a header, then every robot at every step 0..120

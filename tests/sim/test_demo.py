"""The demo scenario (``make demo``, issue 20): the paper's seven productions at work for the whole run.

Targets, on seeds 0–19 at the scenario's own run length: the list is non-empty on at least 60 % of
the steps, and the robot travels at least one world unit in every tenth of the run. The paper's
world (``clyde``) misses them: its robot turns its camera to a wall with nothing in view and stands
still for the rest of the run.
"""

from __future__ import annotations

import math

import pytest

from mrcps.mrc.program import load_program
from mrcps.resources import example_path
from mrcps.sim.scenario import load_scenario
from mrcps.sim.simulation import Simulation

#: the demo's targets
NON_EMPTY, TENTH_TRAVEL, SEEDS = 0.60, 1.0, range(20)


def demo_figures(name: str, seed: int) -> tuple[float, list[float]]:
    """The fraction of a run's lists that are non-empty, and how far the robot travelled in each tenth of the run."""
    sim = Simulation(load_scenario(name), seed=seed)
    non_empty, lists = 0, 0
    path: list[tuple[float, float]] = []
    for record in sim.run():
        lists += 1
        non_empty += record.count > 0
        path.append((float(sim.bodies.x[0]), float(sim.bodies.y[0])))
    steps = len(path) - 1
    travel = []
    for k in range(10):
        a, b = k * steps // 10, (k + 1) * steps // 10
        travel.append(sum(math.dist(path[t], path[t + 1]) for t in range(a, b)))
    return non_empty / lists, travel


def misses(name: str, seed: int) -> list[str]:
    """What of the demo's targets a run of ``name`` on ``seed`` misses (nothing: it meets them)."""
    share, travel = demo_figures(name, seed)
    out = []
    if share < NON_EMPTY:
        out.append(f"seed {seed}: the list is non-empty on {share:.0%} of the steps")
    still = [k + 1 for k, d in enumerate(travel) if d < TENTH_TRAVEL]
    if still:
        out.append(f"seed {seed}: the robot travels less than {TENTH_TRAVEL:g} unit in tenths {still}")
    return out


def test_the_demo_runs_the_papers_seven_productions_unchanged() -> None:
    demo = load_scenario("clyde-demo")
    (robot,) = demo.system.robots
    paper = load_program(example_path("clyde.prs"))
    assert robot.program.productions == paper.productions and len(paper.productions) == 7
    assert demo.steps == load_scenario("clyde").steps == 1000


@pytest.mark.slow
def test_the_demo_shows_the_program_at_work_for_the_whole_run_on_seeds_0_to_19() -> None:
    missed = [m for seed in SEEDS for m in misses("clyde-demo", seed)]
    assert not missed, "; ".join(missed)


def test_the_papers_world_stalls_which_is_why_the_demo_has_its_own() -> None:
    # seed 0 of `clyde` (the run): 127 of 1,001 lists non-empty, no motion after step 471
    share, travel = demo_figures("clyde", 0)
    assert share < NON_EMPTY and min(travel) < TENTH_TRAVEL
    assert misses("clyde", 0)

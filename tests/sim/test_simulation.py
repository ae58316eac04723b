"""The simulation loop, determinism, metrics, locks and the paper's program against the baseline."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mrcps.mrc.commands import Command, RobotCommand
from mrcps.sim.scenario import load_scenario
from mrcps.sim.simulation import Simulation


def run(name: str, seed: int, steps: int, **world: object) -> Simulation:
    sc = load_scenario(name)
    if world:
        sc.world = dataclasses.replace(sc.world, **world)
    sim = Simulation(sc, seed=seed)
    for _ in sim.run(steps):
        pass
    return sim


def test_same_seed_same_run_other_seed_other_run() -> None:
    a, b, c = run("fleet", 3, 200), run("fleet", 3, 200), run("fleet", 4, 200)
    assert a.metrics_json() == b.metrics_json()
    assert [x.trail for x in a.bodies] == [x.trail for x in b.bodies]
    assert [x.trail for x in a.bodies] != [x.trail for x in c.bodies]


def test_empty_list_never_ends_a_simulation() -> None:
    sc = load_scenario("clyde")
    sc.world = dataclasses.replace(sc.world, humans=0, ducks=0, rats=0, elephant=False)
    sim = Simulation(sc, seed=0)
    records = list(sim.run(50))
    assert len(records) == 51 and all(r.messages == [] for r in records)


def test_camera_messages_reach_the_robot_and_it_chases_rats() -> None:
    sim = Simulation(load_scenario("clyde"), seed=0)
    fired: set[str] = set()
    for rec in sim.run(1000):
        fired |= set(rec.fired)
    assert {"clyde-bot.align_on_rats", "clyde-bot.chase_rats"} <= fired
    assert sim.metrics_json()["rats_caught"] > 0


def test_motion_detector_posts_moving_robots_in_the_global_segment() -> None:
    sim = Simulation(load_scenario("fleet-nolock"), seed=1)
    L, i = sim.layout, sim.layout.primary_bits
    moving_before: set[int] = set()
    reports = 0
    for rec in sim.run(150):
        reported = set()
        for m in rec.external:
            d = L.decode(m)
            if d.kind == "global" and d.payload[i : i + 2] == "00":
                reported.add(d.addressee)
                b = sim.bodies[d.addressee - 1] if d.addressee else None
                assert b is not None
        assert reported == moving_before  # exactly the robots in motion when the list was posted
        reports += len(reported)
        moving_before = {j for j, r in enumerate(sim.mrc.robots, 1) if r.state.motion}
    assert reports > 0


def test_walls_stop_a_robot_and_turn_it_back() -> None:
    sim = Simulation(load_scenario("clyde-random"), seed=0)
    robot, body = sim.mrc.robots[0], sim.bodies[0]
    body.x, body.y = 97.5, 50.0
    robot.state = dataclasses.replace(robot.state, heading=10.0, course=10.0, motion="fast")
    sim._move_robots()
    assert robot.state.motion is None and math.isclose(robot.state.heading, 170.0)
    assert body.x <= 100 - body.radius


def test_a_moving_robot_catches_a_rat_which_runs_off() -> None:
    sim = Simulation(load_scenario("clyde-random"), seed=0)
    rat = next(o for o in sim.occupants if o.kind == "rat")
    body, robot = sim.bodies[0], sim.mrc.robots[0]
    body.x, body.y = 50.0, 50.0
    rat.x, rat.y = 52.0, 50.0
    robot.state = dataclasses.replace(robot.state, heading=0.0, course=0.0, motion="move")
    sim._move_robots()
    assert sim.metrics[0]["rats_caught"] == 1
    assert math.hypot(rat.x - body.x, rat.y - body.y) >= 25


def test_grasp_counts_rats_grasped() -> None:
    sim = Simulation(load_scenario("clyde-random"), seed=0)
    rat = next(o for o in sim.occupants if o.kind == "rat")
    body, robot = sim.bodies[0], sim.mrc.robots[0]
    body.x, body.y, rat.x, rat.y = 50.0, 50.0, 53.0, 50.0
    robot.state = dataclasses.replace(robot.state, heading=0.0, course=0.0)
    out = robot.apply(RobotCommand(Command.GRASP), sim)
    assert out.applied
    sim._apply_outcomes(0, [out])
    assert sim.metrics[0]["rats_grasped"] == 1 and robot.state.holding is None


@pytest.mark.parametrize("seed", range(4))
def test_fleet_with_locks_never_collides_and_keeps_the_invariant(seed: int) -> None:
    sim = Simulation(load_scenario("fleet"), seed=seed)
    assert sim.locks is not None
    for _ in sim.run(1000):
        for body in sim.bodies:
            occupied = sim.cfg.quadrants_overlapped(body.x, body.y, body.radius)
            assert occupied <= sim.locks.held(body.index)  # every robot's disc is in quadrants it holds
        for a in range(sim.n):
            for b in range(a + 1, sim.n):
                ba, bb = sim.bodies[a], sim.bodies[b]
                assert math.hypot(ba.x - bb.x, ba.y - bb.y) >= ba.radius + bb.radius
    m = sim.metrics_json()
    assert m["robot_collisions"] == 0 and m["lock_grants"] > 0


def test_fleet_without_locks_collides() -> None:
    total = sum(run("fleet-nolock", s, 1000).metrics_json()["robot_collisions"] for s in range(4))
    assert total > 0


def test_lock_messages_are_never_dropped() -> None:
    sc = load_scenario("fleet")
    sim = Simulation(sc, seed=2, capacity=6)
    L = sim.layout
    for rec in sim.run(300):
        posted = [m for m in rec.external if L.decode(m).kind == "global"]
        assert set(posted) <= set(rec.messages)
        assert not any(L.decode(m).kind == "global" for m in rec.dropped)


def test_relay_spotters_post_and_chasers_act_on_it() -> None:
    sim = Simulation(load_scenario("relay"), seed=0)
    fired: set[str] = set()
    posted = 0
    for rec in sim.run(600):
        fired |= set(rec.fired)
        posted += sum(sim.layout.decode(m).kind == "posted-global" for m in rec.messages)
    assert posted > 0 and "spotter1.report_rat" in fired
    assert {"chaser1.freeze", "chaser1.search", "chaser2.freeze", "chaser2.search"} & fired
    assert all(r.state.motion is None for r in sim.mrc.robots[:2])  # spotters never move


@pytest.mark.slow
def test_papers_program_clearly_beats_the_random_baseline() -> None:
    def means(name: str) -> tuple[float, float]:
        ms = [run(name, s, 1000).metrics_json() for s in range(20)]
        return float(np.mean([m["rats_caught"] for m in ms])), float(np.mean([m["steps_near_elephant"] for m in ms]))

    rats_p, near_p = means("clyde")
    rats_r, near_r = means("clyde-random")
    assert rats_p > 2 * rats_r
    assert near_p < 0.75 * near_r

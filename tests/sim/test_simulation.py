"""The simulation loop, determinism, metrics, locks and the paper's program against the baseline."""

from __future__ import annotations

import dataclasses
import json
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest

from mrcps.errors import ConfigError
from mrcps.mrc.commands import Command, RobotCommand
from mrcps.resources import example_path
from mrcps.sim.advance import count_outcomes, move_robots
from mrcps.sim.camera import camera_payload
from mrcps.sim.locks import lock_productions
from mrcps.sim.scale import measure_scale, scale_scenario_text
from mrcps.sim.scenario import Scenario, load_scenario
from mrcps.sim.simulation import Simulation
from mrcps.sim.world import ELEPHANT


def run(name: str, seed: int, steps: int, **world: object) -> Simulation:
    sc = load_scenario(name)
    if world:
        sc.world = dataclasses.replace(sc.world, **world)
    sim = Simulation(sc, seed=seed, trails=True)
    for _ in sim.run(steps):
        pass
    return sim


def load_scenario_text(text: str) -> Scenario:
    if "[[robot]]" not in text:
        text += f'[[robot]]\nname = "bot"\nprogram = "{example_path("clyde.prs").resolve().as_posix()}"\n'
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.toml"
        path.write_text(text)
        return load_scenario(path)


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


def test_walls_stop_a_robot_and_turn_it_to_the_centre() -> None:
    sim = Simulation(load_scenario("clyde-random"), seed=0)
    robot, body = sim.mrc.robots[0], sim.bodies[0]
    body.x, body.y = 97.5, 20.0
    robot.state = dataclasses.replace(robot.state, heading=10.0, course=10.0, motion="fast")
    move_robots(sim)
    toward_centre = math.degrees(math.atan2(50.0 - body.y, 50.0 - body.x)) % 360.0
    assert robot.state.motion is None and math.isclose(robot.state.heading, toward_centre)
    assert math.isclose(robot.state.course, toward_centre)  # coupled: the course follows
    assert 90.0 < toward_centre < 180.0 and body.x <= 100 - body.radius


def test_a_moving_robot_catches_a_rat_which_runs_off() -> None:
    sim = Simulation(load_scenario("clyde-random"), seed=0)
    rat = next(o for o in sim.occupants if o.kind == "rat")
    body, robot = sim.bodies[0], sim.mrc.robots[0]
    body.x, body.y = 50.0, 50.0
    rat.x, rat.y = 52.0, 50.0
    robot.state = dataclasses.replace(robot.state, heading=0.0, course=0.0, motion="move")
    move_robots(sim)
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
    count_outcomes(sim, [(1, [out])])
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


def test_lock_messages_are_kept_first_within_m_and_each_robots_share() -> None:
    sc = load_scenario("fleet")
    sim = Simulation(sc, seed=2, capacity=14)  # tight: camera and motion messages are dropped
    patterns = sim.codec.protected()
    share = sim.mrc.protect_share
    assert share == 3  # ceil(14 / (4 + 1))

    def lock_message(m: str) -> bool:
        return any(all(p in ("*", c) for p, c in zip(pat, m, strict=True)) for pat in patterns)

    requests = dropped = notices = 0
    for rec in sim.run(300):
        assert len(rec.messages) <= 14
        dropped += len(rec.dropped)
        posted = [m for m in rec.external if lock_message(m)]
        assert set(posted) <= set(rec.messages)  # the supervisor's NEED, GRANT and LEFT are never dropped
        notices += len(posted)
        for j in range(1, sim.n + 1):  # each robot's REQUESTs and UNLOCKs: kept up to its share
            mine = [m for m in [*rec.messages, *rec.dropped] if lock_message(m) and sim.layout.decode(m).robot == j]
            kept = [m for m in mine if m in rec.messages]
            assert len(kept) >= min(share, len(mine))
        requests += sum(lock_message(m) and sim.layout.decode(m).kind == "posted-global" for m in rec.messages)
    assert requests > 0 and dropped > 0 and notices > 0


def test_same_seed_same_trace_byte_for_byte() -> None:
    def trace(name: str) -> list[str]:
        sim = Simulation(load_scenario(name), seed=7)
        return [json.dumps(sim.trace_line(rec), sort_keys=True) for rec in sim.run(150)]

    for name in ("clyde", "fleet", "relay"):
        assert trace(name) == trace(name)


def test_camera_messages_are_the_papers_codes_padded_in_the_external_segment() -> None:
    sim = Simulation(load_scenario("fleet"), seed=1)
    for _ in sim.run(20):
        pass
    ints = sim.post(21)
    want = []
    for j in range(1, sim.n + 1):
        seen = sim.sightings(j)[: sim.cfg.max_camera_messages]
        want += [int(sim.layout.encode_padded(j, "external", camera_payload(s, sim.cfg)), 2) for s in seen]
        assert [m for m, _ in sim.camera_log[j]] == [format(v, f"0{sim.layout.width}b") for v in want[-len(seen) :]][
            : len(seen)
        ]
    assert ints[: len(want)] == want and want


def test_world_numbers_are_checked() -> None:
    for bad in ("vision_range = nan", "robot_speed = inf", "rat_flee_speed = -1.0", "elephants = -1", "width = 3.0"):
        with pytest.raises(ConfigError, match="world"):
            load_scenario_text(f"[world]\n{bad}\n")


def test_scale_scenario_has_the_clyde_density() -> None:
    sc = load_scenario_text(scale_scenario_text(4))
    sim = Simulation(sc, seed=0)
    assert sim.n == 4 and sim.cfg.width == 200.0 and sim.cfg.grid == (4, 4)
    assert int((sim.occupants.kind == ELEPHANT).sum()) == 4 and len(sim.occupants) == 4 * 21
    cells, over = sim.cfg.overlaps(sim.bodies.x, sim.bodies.y, sim.bodies.radius)
    assert (over.sum(axis=1) == 1).all() and len({int(c[o][0]) for c, o in zip(cells, over, strict=True)}) == 4
    for _ in sim.run(30):
        pass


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


def test_scale_benchmark_reports_its_figures() -> None:
    m = measure_scale(4, seconds=0.0, max_steps=4)
    assert m["robots"] == 4 and m["steps"] >= 3 and m["robot_steps_per_s"] > 0
    assert m["world_us_per_robot_step"] > 0 and m["system_us_per_robot_step"] > 0 and m["peak_mb"] > 0


def test_locks_need_a_quadrant_per_robot() -> None:
    sc = load_scenario("fleet")
    sc.world = dataclasses.replace(sc.world, grid=(1, 2))
    with pytest.raises(ConfigError, match="quadrant of its own"):
        Simulation(sc, seed=0)


def test_a_bigger_locked_fleet_keeps_the_invariant() -> None:
    # 16 robots on 8 x 8 quadrants: lock productions for 64 quadrants (6-bit quadrant numbers)
    with tempfile.TemporaryDirectory() as tmp:
        locks = Path(tmp) / "locks.prs"
        locks.write_text(lock_productions(64))
        clyde = example_path("clyde.prs").resolve().as_posix()
        sc = load_scenario_text(
            "[world]\nwidth = 400.0\nheight = 400.0\ngrid = [8, 8]\nhumans = 96\nducks = 96\nrats = 128\n"
            "elephants = 16\nlocks = true\n[system]\ncapacity = 512\nfairness = true\n"
            f'[[robot]]\nname = "bot"\nprogram = ["{clyde}", "{locks.as_posix()}"]\ncount = 16\n'
        )
        sim = Simulation(sc, seed=1)
        assert sim.locks is not None
        for _ in sim.run(200):
            for body in sim.bodies:
                assert sim.cfg.quadrants_overlapped(body.x, body.y, body.radius) <= sim.locks.held(body.index)
            d2 = (sim.bodies.x[:, None] - sim.bodies.x[None, :]) ** 2 + (
                sim.bodies.y[:, None] - sim.bodies.y[None, :]
            ) ** 2
            np.fill_diagonal(d2, np.inf)
            assert d2.min() >= (2 * sim.bodies.radius) ** 2
    m = sim.metrics_json()
    assert m["robot_collisions"] == 0 and m["lock_grants"] > 0


def test_payoffs_are_plain_floats() -> None:
    sim = run("clyde", 0, 50)
    assert all(type(p) is float for p in sim.payoff + sim.last_payoff)  # they end up in rule files


def test_scan_reports_the_nearest_objects_all_around_and_leaves_the_vision_vector() -> None:
    import math

    from mrcps.mrc.commands import Command, RobotCommand

    checked = 0
    for seed in range(10):
        sim = Simulation(load_scenario("clyde"), seed=seed)
        next(iter(sim.run(0)))
        robot, body, cfg = sim.mrc.robots[0], sim.bodies[0], sim.cfg
        occ = sim.occupants
        heading = robot.state.heading
        [outcome] = sim.drive({1: [RobotCommand(Command.SCAN)]})[0]
        assert outcome.applied and robot.state.heading == heading  # the sweep ends where it began
        sim.post(1)  # the image processor's report after the SCAN, with the world as it now is
        dist = [math.hypot(occ.x[i] - body.x, occ.y[i] - body.y) for i in range(len(occ.x))]
        near = sorted((d, i) for i, d in enumerate(dist) if d <= cfg.vision_range)[: cfg.max_camera_messages]
        seen = [s.occupant.id for _, s in sim.camera_log[1]]
        assert seen == [i for _, i in near]
        cone = {s.occupant.id for s in sim.sightings(1)}
        checked += any(i not in cone for _, i in near)  # an object outside the cone was reported
        sim.post(2)  # the step after: the cone again
        assert {s.occupant.id for _, s in sim.camera_log[1]} <= cone
    assert checked > 0


def test_relay_spotters_keep_sweeping_because_the_shared_list_is_never_empty() -> None:
    sim = Simulation(load_scenario("relay"), seed=4)
    records = list(sim.run(300))
    assert not any(r.empty for r in records)
    sweeps = sum(1 for r in records for label in r.fired if label.endswith(".sweep"))
    assert sweeps > 0

"""Where robots start: seeded, in quadrants of their own, facing the arena's centre (issue 11 item 6)."""

from __future__ import annotations

import pytest

from mrcps.sim.motion import START_JITTER
from mrcps.sim.scenario import load_scenario
from mrcps.sim.simulation import Simulation
from mrcps.sim.world import angle_diff, bearing

#: the commands that turn the vision vector or move the robot
ACTIVE = {"LEFT", "RIGHT", "TURN", "ALIGN", "MOVE", "FAST", "SCAN"}


def test_the_clyde_robot_acts_within_its_first_20_steps_on_seeds_0_to_19() -> None:
    late = []
    for seed in range(20):
        sim = Simulation(load_scenario("clyde"), seed=seed)
        commands = [c.split()[0] for rec in sim.run(20) for c in rec.robots[0].commands]
        if not ACTIVE & set(commands):
            late.append(seed)
    assert late == []


@pytest.mark.parametrize("name", ["clyde", "fleet", "relay"])
def test_robots_start_facing_the_arena_centre_give_or_take_the_jitter(name: str) -> None:
    for seed in range(5):
        sim = Simulation(load_scenario(name), seed=seed)
        cx, cy = sim.cfg.width / 2, sim.cfg.height / 2
        for body, robot in zip(sim.bodies, sim.mrc.robots, strict=True):
            towards = bearing(body.x, body.y, cx, cy)
            assert angle_diff(robot.state.heading, towards) <= START_JITTER + 1e-9
            assert robot.state.course == robot.state.heading


def test_placement_is_seeded() -> None:
    def start(seed: int) -> list[tuple[float, float, float]]:
        sim = Simulation(load_scenario("fleet"), seed=seed)
        return [(b.x, b.y, r.state.heading) for b, r in zip(sim.bodies, sim.mrc.robots, strict=True)]

    assert start(3) == start(3)
    assert start(3) != start(4)


def test_the_jitter_differs_between_robots_and_seeds() -> None:
    offsets = set()
    for seed in range(4):
        sim = Simulation(load_scenario("fleet"), seed=seed)
        cx, cy = sim.cfg.width / 2, sim.cfg.height / 2
        for body, robot in zip(sim.bodies, sim.mrc.robots, strict=True):
            offsets.add(round((robot.state.heading - bearing(body.x, body.y, cx, cy)) % 360.0, 6))
    assert len(offsets) == 16

"""The world's fast paths agree with brute-force references: grid, cameras, quadrants, physics."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from mrcps.sim.camera import in_cone, look
from mrcps.sim.motion import Physics
from mrcps.sim.scenario import load_scenario
from mrcps.sim.simulation import Simulation
from mrcps.sim.spatial import Grid, within_reference
from mrcps.sim.world import RAT, Bodies, Occupants, WorldConfig, overlaps_reference

coords = st.floats(0, 100, allow_nan=False, allow_infinity=False)
points = st.lists(st.tuples(coords, coords), min_size=0, max_size=40)


def arrays(pts: list[tuple[float, float]]) -> tuple[np.ndarray, np.ndarray]:
    return np.array([p[0] for p in pts], dtype=float), np.array([p[1] for p in pts], dtype=float)


@given(points, points, st.floats(0.5, 60), st.floats(0.0, 70), st.booleans(), st.sampled_from([0, 10**6]))
def test_grid_finds_exactly_the_pairs_within_the_radius(
    ps: list[tuple[float, float]], qs: list[tuple[float, float]], cell: float, radius: float, strict: bool, small: int
) -> None:
    px, py = arrays(ps)
    qx, qy = arrays(qs)
    qi, pi, d2 = Grid(px, py, cell, 100.0, 100.0, small=small).within(qx, qy, radius, strict=strict)
    assert set(zip(qi.tolist(), pi.tolist(), strict=True)) == within_reference(px, py, qx, qy, radius, strict=strict)
    assert len(qi) == len(set(zip(qi.tolist(), pi.tolist(), strict=True)))  # no pair twice
    assert np.allclose(d2, (px[pi] - qx[qi]) ** 2 + (py[pi] - qy[qi]) ** 2)


def test_grid_finds_points_outside_the_arena() -> None:
    px, py = np.array([-5.0, 105.0]), np.array([50.0, 50.0])
    qi, pi, _ = Grid(px, py, 10.0, 100.0, 100.0, small=0).within(np.array([1.0, 99.0]), np.array([50.0, 50.0]), 6.5)
    assert sorted(zip(qi.tolist(), pi.tolist(), strict=True)) == [(0, 0), (1, 1)]


kinds = st.sampled_from(["human", "duck", "rat", "elephant"])
headings = st.floats(0, 360, exclude_max=True)


@given(
    st.lists(st.tuples(kinds, coords, coords, headings), max_size=30),
    st.lists(st.tuples(coords, coords, headings), min_size=1, max_size=8),
    st.floats(1, 80),
    st.floats(1, 180),
)
def test_every_camera_at_once_sees_what_each_camera_alone_sees(
    occ: list[tuple[str, float, float, float]], robots: list[tuple[float, float, float]], vision: float, half: float
) -> None:
    cfg = WorldConfig(vision_range=vision, cone_half_angle=half)
    occupants = Occupants.from_list(occ) if occ else Occupants(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0))
    bodies = Bodies(np.array([r[0] for r in robots]), np.array([r[1] for r in robots]), 2.0)
    heading = np.array([r[2] for r in robots])
    grid = Grid(occupants.x, occupants.y, vision / 2, cfg.width, cfg.height, small=0)
    image = look(bodies, heading, occupants, grid, cfg)
    for j, (x, y, h) in enumerate(robots, 1):
        want = in_cone(x, y, h, occupants, cfg)
        got = image.sightings(j)
        assert [(s.occupant.id, s.distance, s.bearing) for s in got] == [
            (s.occupant.id, s.distance, s.bearing) for s in want
        ]
        assert image.nearest_bearing(j) == (want[0].bearing if want else None)


@given(
    st.integers(1, 7), st.integers(1, 7), st.floats(0, 100), st.floats(0, 100), st.floats(0.1, 40)
)  # fmt: skip
def test_overlapped_quadrants_agree_with_testing_every_quadrant(gx: int, gy: int, x: float, y: float, r: float) -> None:
    cfg = WorldConfig(grid=(gx, gy))
    want = overlaps_reference(cfg, x, y, r)
    assert cfg.quadrants_overlapped(x, y, r) == want
    cells, over = cfg.overlaps(np.array([x, 50.0]), np.array([y, 50.0]), r)
    assert set(cells[0][over[0]].tolist()) == want and len(cells[0][over[0]]) == len(want)


@given(st.integers(1, 8), st.integers(0, 8), st.integers(0, 8), st.sampled_from([0.5, 1.0, 2.0, 12.5, 25.0]))
def test_overlapped_quadrants_on_grid_lines(g: int, i: int, j: int, r: float) -> None:
    cfg = WorldConfig(grid=(g, g))
    x, y = i * 100.0 / g, j * 100.0 / g + r  # on a vertical line; a radius above a horizontal one
    want = overlaps_reference(cfg, x, y, r)
    assert cfg.quadrants_overlapped(x, y, r) == want
    cells, over = cfg.overlaps(np.array([x]), np.array([y]), r)
    assert set(cells[0][over[0]].tolist()) == want


def test_quadrant_boundaries() -> None:
    cfg = WorldConfig(grid=(4, 4))
    assert cfg.quadrants_overlapped(25.0, 25.0, 2.0) == {0, 1, 4, 5}  # on a corner: all four
    assert cfg.quadrants_overlapped(27.0, 12.0, 2.0) == {1}  # touching the line is not overlapping


def world_with(positions: list[tuple[float, float]], rats: list[tuple[float, float]], small: int = 0) -> Physics:
    cfg = WorldConfig(humans=0, ducks=0, rats=len(rats), elephant=False, grid=(4, 4))
    ph = Physics(cfg, len(positions), np.random.default_rng(0))
    ph.small = small  # 0: every query goes through the grid
    ph.bodies.x[:], ph.bodies.y[:] = arrays(positions)
    ph.occupants.x[:], ph.occupants.y[:] = arrays(rats)
    ph.bodies.touch()
    ph.occupants.touch()
    return ph


body_points = st.lists(st.tuples(st.floats(2, 98), st.floats(2, 98)), min_size=1, max_size=25)
rat_points = st.lists(st.tuples(st.floats(0.6, 99.4), st.floats(0.6, 99.4)), min_size=0, max_size=25)


@given(body_points, st.sampled_from([0, 10**6]))
def test_colliding_pairs_are_every_pair_closer_than_two_radii(positions: list[tuple[float, float]], small: int) -> None:
    ph = world_with(positions, [], small)
    n = len(positions)
    want = {
        a * n + b
        for a in range(n)
        for b in range(a + 1, n)
        if (positions[a][0] - positions[b][0]) ** 2 + (positions[a][1] - positions[b][1]) ** 2 < 16.0
    }
    assert set(ph.colliding_pairs().tolist()) == want


def nearest_robot(ph: Physics, rat: int, limit: float, strict: bool, movers: set[int] | None = None) -> int | None:
    o, b = ph.occupants, ph.bodies
    best = None
    for j in range(len(b)):
        d2 = (o.x[rat] - b.x[j]) ** 2 + (o.y[rat] - b.y[j]) ** 2
        ok = d2 < limit * limit if strict else d2 <= limit * limit
        if ok and (movers is None or j + 1 in movers) and (best is None or d2 < best[0]):
            best = (d2, j)
    return None if best is None else best[1]


@given(body_points, rat_points, st.data(), st.sampled_from([0, 10**6]))
def test_catches_and_flight_go_to_the_nearest_robot(
    positions: list[tuple[float, float]], rats: list[tuple[float, float]], data: st.DataObject, small: int
) -> None:
    ph = world_with(positions, rats, small)
    movers = sorted(data.draw(st.sets(st.integers(1, len(positions)))))
    catcher, caught = ph.catches(np.array(movers, dtype=np.int64))
    want = {}
    for rat in range(len(rats)):
        j = nearest_robot(ph, rat, ph.catch_distance, False, set(movers))
        if j is not None:
            want[rat] = j + 1
    assert dict(zip(caught.tolist(), catcher.tolist(), strict=True)) == want
    qi, rat_ids, d2 = ph._rat_pairs()
    for rat in range(len(rats)):
        flee = [(d, q) for q, r, d in zip(qi, rat_ids, d2, strict=True) if r == rat and d < 144.0]
        j = nearest_robot(ph, rat, ph.cfg.rat_flee_distance, True)
        assert (min(flee)[1] if flee else None) == j


def test_respawned_rats_land_far_from_every_robot() -> None:
    ph = world_with([(50.0, 50.0), (20.0, 80.0)], [(51.0, 50.0), (21.0, 80.0), (5.0, 5.0)])
    ph._rat_pairs()
    ph.respawn(np.array([0, 1]))
    for rat in (0, 1):
        assert min(math.hypot(ph.occupants.x[rat] - x, ph.occupants.y[rat] - y) for x, y in [(50, 50), (20, 80)]) >= 25
    _qi, rat_ids, _ = ph._rat_pairs()
    assert set(rat_ids.tolist()) <= {2}  # the kept pairs are still exact
    assert set(rat_ids.tolist()) == {r for r in range(3) if nearest_robot(ph, r, ph.rat_reach, False) is not None}


def test_the_simulation_answers_surroundings_from_its_index() -> None:
    sim = Simulation(load_scenario("fleet"), seed=5)
    for _ in sim.run(30):
        pass
    for j, robot in enumerate(sim.mrc.robots, 1):
        st_ = robot.state
        want = in_cone(sim.bodies[j - 1].x, sim.bodies[j - 1].y, st_.heading, sim.occupants, sim.cfg)
        assert [s.occupant.id for s in sim.sightings(j)] == [s.occupant.id for s in want]
        turned = dataclasses.replace(st_, heading=(st_.heading + 90.0) % 360.0)  # not the step's image
        want = in_cone(sim.bodies[j - 1].x, sim.bodies[j - 1].y, turned.heading, sim.occupants, sim.cfg)
        assert sim.nearest_in_cone(j, turned) == (want[0].bearing if want else None)
    assert int((sim.occupants.kind == RAT).sum()) == sim.cfg.rats


def test_the_index_and_all_pairs_give_the_same_run() -> None:
    def trace(small: int) -> list[str]:
        sim = Simulation(load_scenario("relay"), seed=3)
        sim.physics.small = small
        lines = [json.dumps(sim.trace_line(rec), sort_keys=True) for rec in sim.run(200)]
        return [*lines, json.dumps(sim.metrics_json(), sort_keys=True)]

    assert trace(0) == trace(10**9)

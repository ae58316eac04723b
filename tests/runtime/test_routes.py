"""Routing by segment alone: a session table and a scenario's compiled sets, no supervisor."""

from __future__ import annotations

import numpy as np

from mrcps.mrc.routing import own_tags, reads
from mrcps.runtime.routes import Routes
from mrcps.runtime.sessions import Session, SessionTable
from mrcps.sim.scenario import load_scenario
from mrcps.sim.simulation import Simulation

SIM = Simulation(load_scenario("fleet"), seed=1)


def _routes() -> tuple[SessionTable, Routes]:
    table = SessionTable(SIM.n)
    return table, Routes(SIM.layout, SIM.mrc.sets, table)


def _session(k: int, batch: int, own_program: bool = False) -> Session:
    return Session(f"{k:016x}", bytes([k]) * 32, b"", batch, own_program)


def test_each_batch_gets_its_robots_own_tags_and_the_tags_their_programs_read() -> None:
    table, routes = _routes()
    for k, batch in ((1, 1), (2, 1), (3, 3), (4, 3)):
        table.begin(k, _session(k, batch))
    got = routes.routes()
    assert [(r.batch, r.robots) for r in got] == [(1, [1, 2]), (3, [3, 4])]
    want = own_tags(SIM.layout, [1, 2]) | reads(SIM.mrc.sets[0], SIM.layout) | reads(SIM.mrc.sets[1], SIM.layout)
    assert np.array_equal(got[0].need, want)
    assert got[1].keys == {3: bytes([3]) * 32, 4: bytes([4]) * 32}


def test_a_robot_with_a_program_of_its_own_gets_the_whole_list() -> None:
    table, routes = _routes()
    table.begin(2, _session(2, 2, own_program=True))
    (route,) = routes.routes()
    assert route.need.all()


def test_a_free_slot_stays_in_its_last_sessions_batch_signed_with_its_ended_key() -> None:
    table, routes = _routes()
    table.begin(1, _session(1, 1))
    table.begin(2, _session(2, 1))
    table.end(2, "gone")
    (route,) = routes.routes()
    assert route.robots == [1, 2] and route.keys[2] == bytes([2]) * 32


def test_routes_are_kept_until_a_session_begins_or_ends() -> None:
    table, routes = _routes()
    table.begin(1, _session(1, 1))
    first = routes.routes()
    assert routes.routes() is first
    table.begin(2, _session(2, 2))
    assert routes.routes() is not first and [r.batch for r in routes.routes()] == [1, 2]

"""The simulated world as parts that own their state (issue 22, item 2): Physics, Cameras,
LockSupervisor and Scoring each snapshot and restore all of their state, and a simulation
restored from its parts' snapshots steps exactly as the one it was taken from."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrcps.errors import CheckpointError
from mrcps.mrc.tags import TagLayout
from mrcps.sim._state_checks import Bounds
from mrcps.sim.locks import GRANT, LEFT, MOTION, NEED, REQUEST, UNLOCK, LockManager, SupervisorCodec, needed_payload
from mrcps.sim.metrics import METRICS
from mrcps.sim.scenario import load_scenario
from mrcps.sim.simulation import Simulation

SCENARIOS = ["fleet", "fleet-nolock", "fleet-motion", "clyde", "clyde-random", "relay"]
PARTS = ["physics", "cameras", "lock_supervisor", "scoring"]
#: the checkpoint's "sim" keys (format version 4)
CHECKPOINT_KEYS = {
    "rng", "ctrl_rng", "mrc_rng", "step_index", "collisions_total", "payoff", "last_payoff", "total", "contact",
    "colliding", "blocked", "fresh", "need", "left", "scanned", "occupants", "bodies", "metrics", "robots", "locks",
}  # fmt: skip
#: the snapshot's keys: the checkpoint's "sim" keys and its body's list and step (the MRC system's)
SNAPSHOT_KEYS = CHECKPOINT_KEYS | {"list", "step"}
#: what the simulation itself keeps that is no state of its own (the parts are compared one by one)
SIM_CONFIG = (
    "scenario", "trails", "cfg", "seed", "supervisor_codec", "layout", "n", "_random_robots", "observers", "judges",
    "mrc",  # the MRC system: a part of its own (tests/mrc/test_snapshot.py)
    *PARTS,
)  # fmt: skip


def state_of(obj: Any) -> Any:
    """Everything ``obj`` holds, recursively, but what its class declares as caches (``_CACHES``)
    or configuration (``_CONFIG``): arrays by dtype, shape and values, generators by their state."""
    if isinstance(obj, np.random.Generator):
        return ("generator", obj.bit_generator.state)
    if isinstance(obj, np.ndarray):
        return ("array", str(obj.dtype), obj.shape, obj.tolist())
    if isinstance(obj, dict):
        return {k: state_of(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [state_of(v) for v in obj]
    if isinstance(obj, set | frozenset):
        return ("set", sorted(obj))
    if hasattr(obj, "__dict__") and not callable(obj):
        skip = {*getattr(type(obj), "_CACHES", ()), *getattr(type(obj), "_CONFIG", ())}
        return (type(obj).__name__, {k: state_of(v) for k, v in vars(obj).items() if k not in skip})
    return obj


def run_to(scenario: str, seed: int, steps: int) -> Simulation:
    """A simulation after ``steps`` steps."""
    sim = Simulation(load_scenario(scenario), seed=seed)
    for _ in sim.run(steps):
        pass
    return sim


def resumed(sim: Simulation, data: dict[str, Any]) -> Simulation:
    """A fresh simulation of ``sim``'s scenario and seed, restored from ``data`` (as a checkpoint is read)."""
    again = Simulation(sim.scenario, seed=sim.seed)
    again.restore(json.loads(json.dumps(data)), sim.step_index)
    return again


def go_on(sim: Simulation, steps: int) -> list[tuple[str, str]]:
    """Each further step's trace line and snapshot (as JSON text)."""
    return [
        (json.dumps(sim.trace_line(r)), json.dumps(sim.snapshot(), sort_keys=True))
        for r in sim.mrc.run((), sim, max_steps=sim.step_index + steps, resume=True)
    ]


@settings(max_examples=20, deadline=None)
@given(st.sampled_from(SCENARIOS), st.integers(0, 10**6), st.integers(0, 30), st.integers(1, 12))
def test_a_restored_simulation_steps_as_the_one_it_was_taken_from(scenario: str, seed: int, k: int, m: int) -> None:
    sim = run_to(scenario, seed, k)
    again = resumed(sim, sim.snapshot())
    assert again.snapshot() == sim.snapshot()
    assert again.mrc.messages == sim.mrc.messages and again.mrc.step_index == sim.mrc.step_index
    assert go_on(again, m) == go_on(sim, m)


def test_the_snapshot_is_the_parts_snapshots_with_disjoint_keys() -> None:
    for scenario in ("fleet", "clyde"):
        sim = run_to(scenario, 1, 5)
        keys = [set(type(getattr(sim, p)).KEYS) for p in [*PARTS, "mrc"]] + [set(Simulation.KEYS)]
        assert sum(len(k) for k in keys) == len(set().union(*keys))  # disjoint
        assert set().union(*keys) == set(sim.snapshot()) == SNAPSHOT_KEYS
        for p, k in zip([*PARTS, "mrc"], keys, strict=False):
            assert set(getattr(sim, p).snapshot()) == k


@settings(max_examples=12, deadline=None)
@given(st.sampled_from(SCENARIOS), st.integers(0, 10**6), st.integers(0, 40), st.sampled_from(PARTS))
def test_a_part_restored_from_its_snapshot_holds_all_the_state_the_original_holds(
    scenario: str, seed: int, k: int, part: str
) -> None:
    """Every attribute a part has is in its snapshot, or declared a cache or configuration: a new
    field that is neither fails here."""
    sim = run_to(scenario, seed, k)
    fresh = Simulation(sim.scenario, seed=seed)
    original, restored = getattr(sim, part), getattr(fresh, part)
    restored.restore(json.loads(json.dumps(original.snapshot())))
    assert state_of(restored) == state_of(original)
    assert restored.snapshot() == original.snapshot()


def test_the_simulation_holds_no_state_but_its_snapshot_and_its_parts() -> None:
    sim = run_to("fleet", 2, 25)
    again = resumed(sim, sim.snapshot())
    assert set(vars(sim)) - set(SIM_CONFIG) == {"ctrl_rng", "step_index"}  # the rest of its snapshot is the mrc's
    mine = {k: v for k, v in vars(sim).items() if k not in SIM_CONFIG}
    assert state_of(mine) == state_of({k: vars(again)[k] for k in mine})
    assert state_of(sim.mrc.rng) == state_of(again.mrc.rng)
    assert [r.state for r in sim.mrc.robots] == [r.state for r in again.mrc.robots]


def test_state_of_sees_a_field_a_part_does_not_snapshot() -> None:
    sim = run_to("fleet", 0, 5)
    fresh = Simulation(sim.scenario, seed=0)
    for part in PARTS:
        original, restored = getattr(sim, part), getattr(fresh, part)
        restored.restore(json.loads(json.dumps(original.snapshot())))
        original.new_field = 1  # as if a part gained a field and its snapshot forgot it
        assert state_of(restored) != state_of(original)


# --- random states of every part ------------------------------------------------------------------


def _rng_state(draw: st.DrawFn) -> dict[str, Any]:
    return dict(np.random.default_rng(draw(st.integers(0, 2**32))).bit_generator.state)


def _array(a: Any, dtype: str) -> dict[str, Any]:
    a = np.asarray(a, dtype=dtype)
    return {"dtype": dtype, "shape": list(a.shape), "data": a.ravel().tolist()}


@st.composite
def part_states(draw: st.DrawFn, sim: Simulation, part: str) -> dict[str, Any]:
    """A valid random state of ``sim``'s ``part`` (as its snapshot holds it)."""
    n, q, step, cfg = sim.n, sim.cfg.quadrants, sim.step_index, sim.cfg
    weights = float(np.abs(sim.scenario.payoff.vector).sum())
    b = Bounds.of(step, sim.mrc.capacity, n, len(sim.occupants), weights)  # what ``step`` steps can reach
    robots = st.integers(1, n)
    if part == "physics":
        data = sim.physics.snapshot()
        for group, count in (("occupants", len(sim.occupants)), ("bodies", n)):
            for axis, hi in (("x", cfg.width), ("y", cfg.height)):
                data[group][axis] = _array(
                    draw(st.lists(st.floats(0.0, hi), min_size=count, max_size=count)), "float64"
                )
            # past every version seen: the cameras' images of this world are keyed by the versions
            data[group]["version"] = getattr(sim, group).version + draw(st.integers(1, 10**6))
        heading = draw(st.lists(st.floats(0.0, 360.0), min_size=len(sim.occupants), max_size=len(sim.occupants)))
        data["occupants"]["heading"] = _array(heading, "float64")
        data["rng"] = _rng_state(draw)
        return data
    if part == "cameras":
        return {"scanned": sorted(draw(st.sets(robots)))}
    if part == "scoring":
        w = len(METRICS)
        counts = draw(st.lists(st.integers(0, min(200, b.count)), min_size=n * w, max_size=n * w))
        payoff = draw(st.lists(st.floats(-b.payoff, b.payoff), min_size=n, max_size=n))
        codes = sorted(draw(st.sets(st.integers(0, n * n - 1), max_size=3)))
        return {
            "collisions_total": draw(st.integers(0, 50)),
            "payoff": payoff,
            "last_payoff": draw(st.lists(st.floats(-b.payoff, b.payoff), min_size=n, max_size=n)),
            "total": _array(payoff, "float64"),
            "contact": _array(draw(st.lists(st.booleans(), min_size=n, max_size=n)), "bool"),
            "colliding": _array(codes, "int64"),
            "metrics": _array(np.reshape(counts, (n, w)), "int64"),
        }
    quads = st.integers(0, q - 1)
    pairs = st.lists(st.tuples(robots, quads), max_size=4, unique=True)
    data: dict[str, Any] = {
        "need": _array(np.reshape(sorted(draw(pairs)), (-1, 2)), "int64"),
        "left": _array(np.reshape(sorted(draw(pairs)), (-1, 2)), "int64"),
        "fresh": _array([], "bool"),
        "blocked": [
            [j, sorted(draw(st.sets(st.integers(0, q - 1), max_size=3)))] for j in sorted(draw(st.sets(robots)))
        ],
        "locks": None,
    }
    if sim.locks is not None:
        pending = [
            [j, sorted(draw(st.sets(quads, min_size=1, max_size=3))), since, draw(st.integers(since, step))]
            for j in sorted(draw(st.sets(robots)))
            for since in [draw(st.integers(0, step))]
        ]
        granted = [draw(st.one_of(st.just(LockManager.ENTERED), st.integers(0, step))) for _ in range(q)]
        data["fresh"] = _array(draw(st.lists(st.booleans(), min_size=q, max_size=q)), "bool")
        data["locks"] = {
            "holder": _array(draw(st.lists(st.integers(0, n), min_size=q, max_size=q)), "int64"),
            "granted_at": _array(granted, "int64"),
            "grants": draw(st.integers(0, 100)),
            "pending": pending,
        }
    return data


@settings(max_examples=40, deadline=None)
@given(st.data(), st.sampled_from(SCENARIOS), st.integers(0, 10**6), st.integers(1, 20), st.sampled_from(PARTS))
def test_a_random_state_of_a_part_round_trips_and_steps_the_same(
    data: st.DataObject, scenario: str, seed: int, k: int, part: str
) -> None:
    sim = run_to(scenario, seed, k)
    state = data.draw(part_states(sim, part))
    getattr(sim, part).restore(json.loads(json.dumps(state)))  # the part in a random (valid) state
    assert json.loads(json.dumps(getattr(sim, part).snapshot())) == json.loads(json.dumps(state))
    again = resumed(sim, sim.snapshot())
    assert getattr(again, part).snapshot() == getattr(sim, part).snapshot()
    assert state_of(getattr(again, part)) == state_of(getattr(sim, part))
    assert go_on(again, 3) == go_on(sim, 3)


def test_a_part_refuses_a_bad_field_in_one_line_naming_it() -> None:
    sim = run_to("fleet", 3, 10)
    cases = [
        ("physics", {**sim.physics.snapshot(), "bodies": {"x": 1}}, "sim.bodies.x: expected an array object"),
        ("cameras", {"scanned": [9]}, r"sim.scanned: 9 is outside 1\.\.4"),
        ("scoring", {**sim.scoring.snapshot(), "payoff": [1.0]}, "sim.payoff: expected 4 numbers"),
        ("lock_supervisor", {**sim.lock_supervisor.snapshot(), "locks": None}, "sim.locks: the scenario's locks"),
    ]
    for part, state, message in cases:
        with pytest.raises(CheckpointError, match=message) as err:
            getattr(sim, part).restore(state)
        assert "\n" not in str(err.value)


# --- the supervisor's messages are the tag layout's ------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 40), st.integers(1, 300), st.integers(0, 50), st.data())
def test_supervisor_messages_are_the_layouts_addressed_messages(
    robots: int, quadrants: int, extra: int, data: st.DataObject
) -> None:
    layout = TagLayout(robots, needed_payload(quadrants, robots) + extra)
    codec = SupervisorCodec(layout, quadrants)
    to = data.draw(st.lists(st.integers(0, robots), min_size=1, max_size=8))
    kinds = data.draw(st.lists(st.sampled_from([MOTION, NEED, GRANT, LEFT]), min_size=len(to), max_size=len(to)))
    qs = data.draw(st.lists(st.integers(0, quadrants - 1), min_size=len(to), max_size=len(to)))
    got = codec.encode(np.array(to), np.array(kinds), np.array(qs))
    want = [int(layout.addressed(0, a, codec.content(k, q)), 2) for a, k, q in zip(to, kinds, qs, strict=True)]
    assert got.tolist() == want and got.dtype == np.dtype(layout.dtype)
    senders = data.draw(st.lists(st.integers(1, robots), min_size=len(to), max_size=len(to)))
    for kind in (REQUEST, UNLOCK):
        posted = [int(layout.addressed(s, 0, codec.content(kind, q)), 2) for s, q in zip(senders, qs, strict=True)]
        noise = [int(layout.addressed(s, 0, codec.content(kind ^ 1, q)), 2) for s, q in zip(senders, qs, strict=True)]
        s_got, q_got = codec.requests(noise + posted, kind)
        assert (s_got.tolist(), q_got.tolist()) == (senders, qs)


def _drive(sim: Simulation, rng: np.random.Generator, steps: int) -> list[str]:
    """``steps`` steps of random commands outside the production system: each step's outcomes and snapshot."""
    out = []
    for _ in range(steps):
        commands = {}
        for j, book in enumerate(sim.mrc.codebooks, 1):
            known = [c for _, c in book.items()]
            commands[j] = [known[int(rng.integers(len(known)))] for _ in range(int(rng.integers(0, 3)))]
        outcomes = sim.drive(commands)
        done = [[(str(o.command), o.applied, o.reason) for o in outs] for outs in outcomes]
        out.append(json.dumps([done, sim.snapshot(), sim.last_payoff], sort_keys=True))
    return out


@settings(max_examples=10, deadline=None)
@given(st.sampled_from(SCENARIOS), st.integers(0, 10**6), st.integers(0, 25), st.integers(1, 10))
def test_a_restored_simulation_drives_as_the_one_it_was_taken_from(scenario: str, seed: int, k: int, m: int) -> None:
    """The one advance without productions (the lock supervisor requests and releases for the robots)."""
    sim = Simulation(load_scenario(scenario), seed=seed)
    _drive(sim, np.random.default_rng(seed), k)
    again = Simulation(sim.scenario, seed=seed)
    again.restore(json.loads(json.dumps(sim.snapshot())))
    assert _drive(again, np.random.default_rng(k), m) == _drive(sim, np.random.default_rng(k), m)

"""The multi-robot system as a part that owns its state (issue 22, review of item 2): its snapshot
holds the list, the step, the selection's generator and every robot's state; a system restored
from it steps exactly as the one it was taken from, and a field it gains but does not snapshot
fails here."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest
from conftest import CLYDE
from hypothesis import given, settings
from hypothesis import strategies as st
from sim.test_parts import state_of

from mrcps.errors import CheckpointError
from mrcps.mrc.program import load_program
from mrcps.mrc.robot import RobotState
from mrcps.mrc.snapshot import NOTHING_HELD
from mrcps.mrc.system import MRCSystem, RobotSpec

CLYDE_PROG = load_program(CLYDE)
#: what the system keeps that no step changes: set by its constructor, or by learning between runs
#: (``set_programs``, ``set_strengths``, ``noise``), or remade on demand (``_matched``)
CONFIG = {
    "specs", "layout", "conflicts", "fairness", "surroundings", "sets", "codebooks", "_interpreter", "protect_share",
    "_overflow", "_names", "offsets", "owner", "capacity", "policy", "external_first", "bid_params", "noise",
    "by_group", "_choose", "_matcher_kind", "productions", "width", "_labels", "_compiled", "_producers", "strengths",
    "_backend", "_recorder", "_matched", "_memo_bytes",
}  # fmt: skip
#: what a step changes: the snapshot's
STATE = {"_state", "step_index", "rng", "robots"}


def system(robots: int, capacity: int, policy: str, seed: int) -> MRCSystem:
    specs = [RobotSpec(f"r{j}", CLYDE_PROG, state=RobotState(heading=15.0 * j)) for j in range(1, robots + 1)]
    return MRCSystem(specs, payload=3, capacity=capacity, policy=policy, seed=seed)


def world(mrc: MRCSystem, rng: np.random.Generator) -> list[str]:
    """A step's camera messages: each robot sees one of the eight sightings, or nothing."""
    n = len(mrc.specs)
    return [
        mrc.layout.encode(j, "external", format(int(v), "03b")) for j, v in enumerate(rng.integers(0, 9, n), 1) if v < 8
    ]


def steps(mrc: MRCSystem, count: int, seed: int) -> list[str]:
    rng = np.random.default_rng(seed)
    return [json.dumps([mrc.step(world(mrc, rng)).to_json(), mrc.snapshot()]) for _ in range(count)]


def restored(mrc: MRCSystem, robots: int, capacity: int, policy: str, seed: int) -> MRCSystem:
    again = system(robots, capacity, policy, seed)
    again.restore(json.loads(json.dumps(mrc.snapshot())))
    return again


def mine(mrc: MRCSystem) -> dict[str, Any]:
    return {k: v for k, v in vars(mrc).items() if k not in CONFIG}


@settings(max_examples=30, deadline=None)
@given(
    st.integers(1, 4), st.integers(1, 6), st.sampled_from(["priority", "random", "bid", "strength"]),
    st.integers(0, 10**6), st.integers(0, 25), st.integers(1, 10),
)  # fmt: skip
def test_a_restored_system_steps_as_the_one_it_was_taken_from(
    robots: int, capacity: int, policy: str, seed: int, k: int, m: int
) -> None:
    mrc = system(robots, capacity, policy, seed)
    mrc.reset(world(mrc, np.random.default_rng(seed)))
    steps(mrc, k, seed + 1)
    again = restored(mrc, robots, capacity, policy, seed + 7)  # another seed: the generator is the snapshot's
    assert again.snapshot() == mrc.snapshot()
    assert again.messages == mrc.messages and again.step_index == mrc.step_index
    assert state_of(mine(again)) == state_of(mine(mrc))
    assert steps(again, m, seed + 2) == steps(mrc, m, seed + 2)


def test_the_system_holds_no_state_but_its_snapshot_and_its_configuration() -> None:
    mrc = system(3, 2, "random", 4)
    steps(mrc, 6, 1)
    assert set(vars(mrc)) - CONFIG == STATE
    assert set(mrc.snapshot()) == set(MRCSystem.KEYS) == {"list", "step", "mrc_rng", "robots"}


def test_state_of_sees_a_field_the_snapshot_does_not_hold() -> None:
    mrc = system(2, 3, "random", 5)
    steps(mrc, 4, 1)
    again = restored(mrc, 2, 3, "random", 5)
    assert state_of(mine(again)) == state_of(mine(mrc))
    mrc.new_field = 1  # type: ignore[attr-defined]  # as if the system gained a field and its snapshot forgot it
    assert state_of(mine(again)) != state_of(mine(mrc))
    assert set(vars(mrc)) - CONFIG != STATE


def test_placing_the_restored_list_interprets_nothing_and_draws_nothing() -> None:
    mrc = system(2, 2, "random", 3)
    steps(mrc, 5, 2)
    data = mrc.snapshot()
    again = system(2, 2, "random", 3)
    again.restore({**data, "list": [again.layout.encode(1, "control", "110")]})  # a FAST command on the list
    assert [r.state for r in again.robots] == [r.state for r in mrc.robots]
    assert again.rng.bit_generator.state == mrc.rng.bit_generator.state


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        ({"step": -1}, "step: -1 is outside 0..1,0"),
        ({"list": "0"}, "list: expected 7-bit messages"),
        ({"list": ["0" * 8] * 3}, "list: 3 messages, over the list's capacity of 2"),
        ({"list": ["0" * 7, "0" * 7]}, r"list: a message repeats \(a list is a set\)"),
        ({"list": ["2" * 7]}, "list: message 0 is not a 7-bit message"),
        ({"mrc_rng": {"bit_generator": "MT19937"}}, "mrc_rng: not a PCG64 generator state"),
        ({"robots": []}, "robots: expected 2 robot states"),
        ({"robots": [{"heading": 0}, {}]}, r"robots\[1\]: expected the fields heading, course"),
    ],
)
def test_a_bad_field_is_refused_in_one_line_naming_it(edit: dict[str, Any], message: str) -> None:
    mrc = system(2, 2, "random", 3)
    steps(mrc, 3, 1)
    with pytest.raises(CheckpointError, match=message) as err:
        system(2, 2, "random", 3).restore({**mrc.snapshot(), **edit})
    assert "\n" not in str(err.value)


def test_a_robot_state_is_refused_field_by_field_under_the_name_it_is_given() -> None:
    mrc = system(2, 2, "random", 3)
    data = mrc.snapshot()
    data["robots"][1] = {**data["robots"][1], "course": 400.0}
    with pytest.raises(CheckpointError, match=r"^sim.robots\[2\].course: 400.0 is outside 0..360$"):
        system(2, 2, "random", 3).restore(data, where={"robots": "sim.robots"})
    data["robots"][1] = {**data["robots"][1], "course": 0.0, "holding": {"thing": 1}}
    with pytest.raises(CheckpointError, match=r"sim.robots\[2\].holding: expected null"):
        system(2, 2, "random", 3).restore(data, NOTHING_HELD, {"robots": "sim.robots"})


def test_a_state_holding_what_the_surroundings_cannot_name_is_not_snapshot() -> None:
    mrc = system(1, 2, "priority", 0)
    mrc.robots[0].state = RobotState(holding=object())
    with pytest.raises(TypeError, match="cannot checkpoint robot 1 holding"):
        mrc.snapshot()

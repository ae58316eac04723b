"""The versioned ``--trace`` file: a header, then one complete step line per list, valid against the shipped schema."""

from __future__ import annotations

import json
from typing import Any

import jsonschema
import pytest

from mrcps.cli import main
from mrcps.sim.scenario import load_scenario
from mrcps.sim.simulation import Simulation
from mrcps.sim.tracefile import VERSION, header, is_header, schema, step_line


def _trace(tmp_path, capsys, *args: str) -> list[dict[str, Any]]:  # type: ignore[no-untyped-def]
    path = tmp_path / "t.jsonl"
    assert main(["sim", *args, "--trace", str(path)]) == 0
    capsys.readouterr()
    return [json.loads(x) for x in path.read_text().splitlines()]


@pytest.fixture(scope="module")
def validator() -> jsonschema.protocols.Validator:
    cls = jsonschema.validators.validator_for(schema())
    cls.check_schema(schema())
    return cls(schema())


def test_a_trace_is_a_header_then_steps_0_to_n_and_every_line_fits_the_schema(tmp_path, capsys, validator) -> None:  # type: ignore[no-untyped-def]
    lines = _trace(tmp_path, capsys, "fleet", "--steps", "40", "--seed", "3")
    head, steps = lines[0], lines[1:]
    assert is_header(head) and "step" not in head and head["version"] == VERSION
    assert (head["scenario"], head["seed"], head["steps"], head["robots"]) == ("fleet", 3, 40, 4)
    assert [s["step"] for s in steps] == list(range(41))
    for line in lines:
        validator.validate(line)
    for s in steps:
        assert len(s["world"]["robots"]) == head["robots"] and len(s["world"]["occupants"]) == head["occupants"]
        assert len(s["world"]["locks"]) == head["arena"]["quadrants"]
        for key in ("messages", "external", "dropped"):
            assert s[key] == sorted(s[key]) and all(isinstance(m, str) for m in s[key])
        assert [d["message"] for d in s["list"]] == s["messages"]
        assert [d["message"] for d in s["dropped_decoded"]] == s["dropped"]


def test_a_line_breaks_the_schema_when_a_key_is_missing_or_mistyped(tmp_path, capsys, validator) -> None:  # type: ignore[no-untyped-def]
    line = _trace(tmp_path, capsys, "clyde", "--steps", "2")[2]
    for bad in ({k: v for k, v in line.items() if k != "world"}, {**line, "messages": "0101"}):
        with pytest.raises(jsonschema.ValidationError):
            validator.validate(bad)


def test_the_decoded_views_agree_with_the_raw_keys(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    lines = _trace(tmp_path, capsys, "fleet", "--steps", "60", "--seed", "1")
    head, steps = lines[0], lines[1:]
    seen_lock, final = set(), steps[-1]["metrics"]
    events: dict[str, int] = {}
    for s in steps:
        for d in s["list"]:
            if d["kind"] == "external":
                assert d["meaning"].split(",")[0] in ("human", "duck", "rat", "elephant")
            if d["kind"] == "control":  # the command the robot issued, or lost in a conflict
                me = s["world"]["robots"][d["robot"] - 1]
                assert d["meaning"] in {*me["commands"], *me["conflicts_lost"], "(no command)"}, d
        fired = {j: r["fired"] for j, r in s["robots"].items() if r["fired"]}
        assert s["fired_by"] == fired and sorted(x for v in fired.values() for x in v) == sorted(s["fired"])
        for r in s["world"]["robots"]:
            assert r["commands"] == s["robots"][str(r["robot"])]["commands"]
            assert all(0 <= o < head["occupants"] for o in r["sees"])
        seen_lock |= {e["event"] for e in s["lock_events"]}
        for e in s["events"]:
            events[e["kind"]] = events.get(e["kind"], 0) + e["count"]
    assert {"NEED", "REQUEST", "GRANT"} <= seen_lock
    assert events.get("rats_caught", 0) == final["rats_caught"]
    assert events.get("elephant_contacts", 0) == final["elephant_contacts"]


def test_the_simulations_trace_line_is_the_builder_the_supervisor_calls() -> None:
    sim = Simulation(load_scenario("relay"), seed=4)
    twin = Simulation(load_scenario("relay"), seed=4)
    assert header(sim, 10) == twin.trace_header(10)
    for a, b in zip(sim.run(10), twin.run(10), strict=True):
        assert json.dumps(step_line(sim, a)) == json.dumps(twin.trace_line(b))


def test_a_line_in_memory_is_the_line_read_back() -> None:
    """Only JSON types: the web view given the dict and a reader of the file see the same line."""
    sim = Simulation(load_scenario("fleet"), seed=0)
    for record in sim.run(5):
        line = step_line(sim, record)
        assert json.loads(json.dumps(line)) == line


@pytest.mark.parametrize("scenario", ["fleet", "relay"])
def test_what_each_robot_sees_is_its_camera_log(scenario: str) -> None:
    """``sees`` (all robots from the image's arrays at once) against the camera log (one robot at a time)."""
    sim = Simulation(load_scenario(scenario), seed=1)
    for record in sim.run(40):
        line = step_line(sim, record)
        for r in line["world"]["robots"]:
            assert r["sees"] == [s.occupant.id for _, s in sim.camera_log.get(r["robot"], [])]


def test_a_robot_that_scanned_sees_all_around_it() -> None:
    from mrcps.mrc.commands import Command, RobotCommand
    from mrcps.sim.tracefile import world_json

    sim = Simulation(load_scenario("fleet-nolock"), seed=2)
    list(sim.run(1))
    sim.drive({j: [RobotCommand(Command.HALT)] for j in range(1, sim.n + 1)})
    sim.drive({2: [RobotCommand(Command.SCAN)]})
    sim.post(sim.step_index + 1)
    assert 2 in sim.cameras.scanned_last()
    for r in world_json(sim)["robots"]:
        assert r["sees"] == [s.occupant.id for _, s in sim.camera_log.get(r["robot"], [])]


def test_a_message_is_decoded_by_segment_lock_type_and_addressee() -> None:
    from mrcps.sim.tracefile import decode_message

    sim = Simulation(load_scenario("relay"), seed=1)  # 4 robots, 7 payload bits: tags 3 + 2 bits, content 4
    codec = sim.supervisor_codec
    assert codec is not None
    meaning = {m: decode_message(sim, m)["meaning"] for m in (
        "000010000000",  # primary tag 0 with a secondary tag: in no segment
        "101001111111",  # primary tag 5 of 4 robots
        sim.layout.addressed(0, 2, codec.content(2, 1)),
        sim.layout.addressed(1, 0, "1111"),
        sim.layout.addressed(1, 2, "0001"),
    )}  # fmt: skip
    assert list(meaning.values()) == [
        "in no segment",
        "in no segment",
        "GRANT quadrant 1 (to robot 2)",
        "REQUEST quadrant 3",
        "to robot 2: 0001",
    ]
    assert decode_message(sim, "101001111111")["payload"] == "1111111"
    assert decode_message(sim, "001110001111")["segment"] == "robot1.posted-global"

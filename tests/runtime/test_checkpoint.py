"""Checkpoints (issue 12, item 6): versioned JSON with a checksum that can run no code."""

from __future__ import annotations

import hashlib
import io
import json
import pickle
from pathlib import Path

import numpy as np
import pytest

from mrcps.runtime.checkpoint import CheckpointError, read_checkpoint, restore_sim, sim_state, write_checkpoint
from mrcps.runtime.supervisor import Supervisor
from mrcps.runtime.transport import InProcessBus, InProcessTransport
from mrcps.sim.scenario import load_scenario
from mrcps.sim.simulation import Simulation
from runtime.test_inprocess import KEYS, lines, start


def run_to(scenario: str, seed: int, steps: int) -> tuple[Simulation, list[str]]:
    sim = Simulation(load_scenario(scenario), seed=seed)
    last: list[str] = []
    for rec in sim.run(steps):
        last = rec.messages
    return sim, last


def save(tmp_path: Path, scenario: str = "fleet", seed: int = 3, steps: int = 40) -> Path:
    sim, last = run_to(scenario, seed, steps)
    path = tmp_path / "ck.json"
    write_checkpoint(path, sim=sim, step=steps, messages=last, absent=[(5, 2, "stalled")])
    return path


def rewrite(path: Path, edit) -> None:  # type: ignore[no-untyped-def]
    """Edit a checkpoint's body and recompute its checksum (a deliberate, well-formed edit)."""
    data = json.loads(path.read_text())
    edit(data["body"])
    canonical = json.dumps(data["body"], sort_keys=True, separators=(",", ":")).encode()
    data["sha256"] = hashlib.sha256(canonical).hexdigest()
    path.write_text(json.dumps(data))


@pytest.mark.parametrize("scenario", ["fleet", "fleet-nolock", "clyde", "relay"])
def test_the_simulation_state_round_trips(tmp_path: Path, scenario: str) -> None:
    sim, last = run_to(scenario, 5, 60)
    path = tmp_path / "ck.json"
    write_checkpoint(path, sim=sim, step=60, messages=last, absent=[])
    again, step, messages, absent = read_checkpoint(path, load_scenario(scenario))
    assert (step, messages, absent) == (60, last, [])
    assert sim_state(again) == sim_state(sim)
    go_on = [lines(s.mrc.run((), s, max_steps=90, resume=True)) for s in (again, sim)]
    assert go_on[0] == go_on[1] and len(go_on[0]) == 30


def test_a_checkpoint_does_not_grow_with_the_run(tmp_path: Path) -> None:
    sizes = []
    for steps in (20, 400):
        sizes.append(save(tmp_path, steps=steps).stat().st_size)
    assert sizes[1] < 1.1 * sizes[0]


def test_a_pickle_never_runs(tmp_path: Path) -> None:
    marker = tmp_path / "ran"

    class Exploit:
        def __reduce__(self):  # type: ignore[no-untyped-def]
            return (Path.touch, (marker,))

    path = tmp_path / "ck.pickle"
    path.write_bytes(pickle.dumps({"format": "mrcps-checkpoint-2", "sim": Exploit()}))
    with pytest.raises(CheckpointError, match="not a JSON checkpoint"):
        read_checkpoint(path, load_scenario("fleet"))
    assert not marker.exists()


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda b: b.update(step=b["step"] + 1), "differs from the simulation's step"),
        (lambda b: b["sim"].update(step_index="7"), "sim.step_index: expected a int"),
        (lambda b: b["sim"]["bodies"]["x"].update(dtype="object"), "sim.bodies.x: dtype 'object'"),
        (lambda b: b["sim"]["bodies"]["x"]["data"].pop(), "values for shape"),
        (lambda b: b["sim"]["occupants"]["x"].update(shape=[1]), "sim.occupants.x: shape"),
        (lambda b: b["sim"]["rng"].update(bit_generator="MT19937"), "sim.rng: not a PCG64"),
        (lambda b: b["sim"]["robots"][0].update(motion=3), r"sim.robots\[1\].motion: wrong type"),
        (lambda b: b["sim"].pop("locks"), "missing 'locks'"),
        (lambda b: b.update(list=["0101"]), "list: expected 14-bit messages"),
        (lambda b: b.update(scenario_sha256="0"), "written for another scenario"),
        (lambda b: b.update(absent=[[1, 2]]), "absent: expected"),
    ],
)
def test_an_edited_checkpoint_is_refused_naming_the_field(tmp_path: Path, edit, message: str) -> None:  # type: ignore[no-untyped-def]
    path = save(tmp_path)
    rewrite(path, edit)
    with pytest.raises(CheckpointError, match=message):
        read_checkpoint(path, load_scenario("fleet"))


def test_an_edit_without_the_checksum_and_another_version_are_refused(tmp_path: Path) -> None:
    path = save(tmp_path)
    data = json.loads(path.read_text())
    data["body"]["step"] += 1
    path.write_text(json.dumps(data))
    with pytest.raises(CheckpointError, match="checksum mismatch"):
        read_checkpoint(path, load_scenario("fleet"))
    data["version"] = 2
    path.write_text(json.dumps(data))
    with pytest.raises(CheckpointError, match="version 2; this mrcps reads version 3"):
        read_checkpoint(path, load_scenario("fleet"))


def test_corrupted_checkpoints_give_a_clear_error_never_a_traceback(tmp_path: Path) -> None:
    good = save(tmp_path).read_bytes()
    rng = np.random.default_rng(0)
    path = tmp_path / "bad.json"
    for i in range(60):
        data = bytearray(good)
        if i % 3 == 0:
            data = data[: int(rng.integers(0, len(data)))]
        else:
            for _ in range(int(rng.integers(1, 4))):
                data[int(rng.integers(0, len(data)))] = int(rng.integers(0, 256))
        path.write_bytes(bytes(data))
        with pytest.raises(CheckpointError):
            read_checkpoint(path, load_scenario("fleet"))


def test_the_trace_is_on_disk_before_each_checkpoint(tmp_path: Path) -> None:
    ck, trace_path = tmp_path / "ck.json", tmp_path / "t.jsonl"
    with trace_path.open("w") as trace:
        _, sup, _, _ = start("fleet", seed=6, checkpoint=ck, trace=trace)
        sup.wait_for_robots(1)
        for record in sup.run(15):
            on_disk = trace_path.read_text().count("\n")
            assert on_disk == record.step + 1
            assert json.loads(ck.read_text())["body"]["step"] == record.step


def test_resume_reproduces_the_absences_and_the_trace(tmp_path: Path) -> None:
    ck = tmp_path / "ck.json"
    bus, first, procs, _ = start("fleet-nolock", seed=2, checkpoint=ck)
    first.wait_for_robots(1)
    run = first.run(40)
    for _ in range(6):
        next(run)
    bus._subs = [
        (e, h) for e, h in bus._subs if getattr(h, "__self__", None) not in (procs[3], procs[3].worker)
    ]  # 3 stalls
    part1 = [next(run) for _ in range(10)]
    assert first.absent_log and first.absent_log[0][1] == 3
    second = Supervisor(
        load_scenario("fleet-nolock"), InProcessTransport(InProcessBus()), KEYS, resume=ck, log=io.StringIO()
    )
    assert second.absent_log == first.absent_log and second.step == part1[-1].step


def test_a_sim_state_written_back_into_a_fresh_simulation_gives_the_same_state() -> None:
    sim, _ = run_to("fleet", 9, 30)
    fresh = Simulation(load_scenario("fleet"), seed=9)
    restore_sim(fresh, json.loads(json.dumps(sim_state(sim))))
    assert sim_state(fresh) == sim_state(sim)


def test_resume_from_a_bad_checkpoint_is_one_line_and_exit_2(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("zenoh")
    from mrcps.cli import main

    bad = tmp_path / "ck.json"
    bad.write_bytes(b"\x80\x04 not json")
    assert main(["supervisor", "fleet", "--listen", "tcp/127.0.0.1:0", "--resume", str(bad)]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1
    assert f"--resume {bad}: not a JSON checkpoint" in captured.err


def test_a_checkpoint_every_n_steps_resumes_to_the_same_trace(tmp_path: Path) -> None:
    ck = tmp_path / "ck.json"
    _, first, _, _ = start("fleet", seed=6, checkpoint=ck, checkpoint_every=7)
    first.wait_for_robots(1)
    run = first.run(40)
    part1 = [lines([next(run)])[0] for _ in range(17)]  # steps 0..16: the last checkpoint is step 14
    assert json.loads(ck.read_text())["body"]["step"] == 14
    _, second, _, _ = start("fleet", seed=1, resume=ck)
    second.wait_for_robots(1)
    sim = Simulation(load_scenario("fleet"), seed=6)
    assert part1[:15] + lines(second.run(40)) == lines(sim.run(40))

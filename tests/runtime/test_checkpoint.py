"""Checkpoints (issue 12, item 6; issue 21, item 4): versioned JSON signed with a keyed MAC, every
field checked for its range on load; a resumed run continues the first run's trace."""

from __future__ import annotations

import hashlib
import io
import json
import os
import pickle
import signal
import stat
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrcps.errors import ConfigError
from mrcps.runtime.checkpoint import (
    CheckpointError,
    CheckpointKey,
    continue_trace,
    key_file,
    read_checkpoint,
    restore_sim,
    sim_state,
    write_checkpoint,
)
from mrcps.runtime.session import KeyPair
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
    """Edit a checkpoint's body and sign it again with its key file: a well-signed edit (as if by
    a buggy or hostile hand that holds the key), which the range checks must catch."""
    data = json.loads(path.read_text())
    edit(data["body"])
    data["mac"] = CheckpointKey.of(path).mac(data["body"])
    path.write_text(json.dumps(data))


def entry(*keys: Any, value: Any):  # type: ignore[no-untyped-def]
    """An edit setting the body's entry at ``keys`` (dict keys and list indices) to ``value``."""

    def edit(body: dict[str, Any]) -> None:
        obj: Any = body
        for k in keys[:-1]:
            obj = obj[k]
        obj[keys[-1]] = value

    return edit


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


def test_an_edit_with_a_recomputed_sha256_is_refused(tmp_path: Path) -> None:
    """A plain digest detects corruption, not an edit: the old format's sha256, recomputed after
    the edit, resumed (metrics -4e15). The keyed MAC cannot be recomputed without the key."""
    path = save(tmp_path)
    data = json.loads(path.read_text())
    data["body"]["sim"]["metrics"]["data"][0] = -4 * 10**15
    canonical = json.dumps(data["body"], sort_keys=True, separators=(",", ":")).encode()
    data["sha256"] = hashlib.sha256(canonical).hexdigest()
    path.write_text(json.dumps(data))
    with pytest.raises(CheckpointError, match="expected the keys format, version, signed_with, mac, body"):
        read_checkpoint(path, load_scenario("fleet"))
    del data["sha256"]
    path.write_text(json.dumps(data))
    with pytest.raises(CheckpointError) as err:
        read_checkpoint(path, load_scenario("fleet"))
    assert str(err.value) == (
        f"--resume {path}: signature mismatch: edited, corrupted, or not signed with the key file beside it"
    )


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda b: b.update(step=b["step"] + 1), "differs from the simulation's step"),
        (entry("sim", "step_index", value="7"), "sim.step_index: expected an integer"),
        (entry("sim", "bodies", "x", "dtype", value="object"), "sim.bodies.x: dtype 'object'"),
        (lambda b: b["sim"]["bodies"]["x"]["data"].pop(), "values for shape"),
        (entry("sim", "occupants", "x", "shape", value=[1]), "sim.occupants.x: shape"),
        (entry("sim", "rng", "bit_generator", value="MT19937"), "sim.rng: not a PCG64"),
        (entry("sim", "robots", 0, "motion", value=3), r"sim.robots\[1\].motion: wrong type"),
        (lambda b: b["sim"].pop("locks"), "missing 'locks'"),
        (entry("list", value=["0101"]), "list: message 0 is not a 14-bit message"),
        (entry("scenario_sha256", value="0"), "written for another scenario"),
        (entry("absent", value=[[1, 2]]), "absent: expected"),
        # the cases: each resumed with a recomputed digest (kind 99 then crashed)
        (
            entry("sim", "metrics", "data", 0, value=-4 * 10**15),
            r"sim.metrics\[0\]: -4000000000000000 is outside 0\.\.",
        ),
        (lambda b: b.update(step=10**30) or b["sim"].update(step_index=10**30), "step: expected an integer in 0..1,0"),
        (entry("sim", "robots", 0, "motion", value="teleport"), r"sim.robots\[1\].motion: 'teleport' is not null"),
        (entry("sim", "occupants", "radius", "data", 0, value=-3.0), "sim.occupants.radius: differs from the scenario"),
        (
            entry("list", value=[format(i, "014b") for i in range(10**4)]),
            "list: 10,000 messages, over the list's capacity of 64",
        ),
        (entry("absent", value=[[5, 999, "stalled"]]), r"absent: robot 999 is outside 1\.\.4"),
        (entry("absent", value=[[5, 2, "x" * 100_000]]), "absent: a reason must be a string of at most 300 characters"),
        (entry("sim", "occupants", "kind", "data", 0, value=99), "sim.occupants.kind: differs from the scenario"),
        # every other class of field
        (entry("seed", value=-1), "seed: expected an integer in 0..2"),
        (entry("absent", value=[[41, 2, "stalled"]]), r"absent: step 41 is outside 0\.\.40"),
        (entry("sim", "bodies", "x", "data", 0, value=1e9), r"sim.bodies.x\[0\]: 1000000000.0 is outside 0.0\.\.100.0"),
        (entry("sim", "occupants", "y", "data", 3, value=-0.5), r"sim.occupants.y\[3\]: -0.5 is outside"),
        (
            entry("sim", "occupants", "heading", "data", 0, value=1e308),
            r"sim.occupants.heading\[0\]: 1e\+308 is outside",
        ),
        (entry("sim", "robots", 1, "heading", value=-1), r"sim.robots\[2\].heading: -1 is outside 0\.\.360"),
        (entry("sim", "robots", 1, "course", value=720.0), r"sim.robots\[2\].course: 720.0 is outside 0\.\.360"),
        (entry("sim", "robots", 0, "executed", value=-5), r"sim.robots\[1\].executed: -5 is outside 1\.\."),
        (
            entry("sim", "robots", 0, "holding", value={"occupant": 0}),
            r"sim.robots\[1\].holding: occupant 0 \(elephant\) is not small",
        ),
        (entry("sim", "robots", 0, "holding", value={"occupant": 10**6}), r"sim.robots\[1\].holding: expected"),
        (entry("sim", "locks", "holder", "data", 0, value=77), r"sim.locks.holder\[0\]: 77 is outside 0\.\.4"),
        (entry("sim", "locks", "granted_at", "data", 0, value=-7), "sim.locks.granted_at: expected steps 0..40"),
        (entry("sim", "locks", "pending", value=[[9, [0], 1, 2]]), r"sim.locks.pending: robot: 9 is outside 1\.\.4"),
        (entry("sim", "locks", "pending", value=[[1, [99], 1, 2]]), r"sim.locks.pending: quadrant: 99 is outside"),
        (entry("sim", "locks", "pending", value=[[1, [0], 5, 2]]), r"sim.locks.pending: renewed: 2 is outside 5\.\.40"),
        (entry("sim", "locks", "grants", value=-1), "sim.locks.grants: -1 is outside"),
        (entry("sim", "collisions_total", value=10**18), "sim.collisions_total: 1000000000000000000 is outside"),
        (entry("sim", "payoff", 0, value=1e300), r"sim.payoff\[1\]: 1e\+300 is outside"),
        (entry("sim", "payoff", 0, value=0.5), "sim.payoff: differs from sim.total"),
        (entry("sim", "total", "data", 0, value=-1e300), r"sim.total\[0\]: -1e\+300 is outside"),
        (entry("sim", "scanned", value=[0]), r"sim.scanned: 0 is outside 1\.\.4"),
        (entry("sim", "scanned", value=[2, 2]), "sim.scanned: entries repeat"),
        (entry("sim", "blocked", value=[[1, [0]], [1, [1]]]), "sim.blocked: robot 1 repeats"),
        (entry("sim", "need", value={"dtype": "int64", "shape": [1, 2], "data": [5, 0]}), "sim.need: a robot outside"),
        (
            entry("sim", "left", value={"dtype": "int64", "shape": [1, 2], "data": [1, 999]}),
            "sim.left: a quadrant outside",
        ),
        (entry("sim", "colliding", value={"dtype": "int64", "shape": [1], "data": [16]}), r"sim.colliding\[0\]: 16 is"),
        (entry("sim", "rng", "state", "inc", value=2**130), r"sim.rng.state.inc: \d+ is outside"),
        (entry("sim", "mrc_rng", "has_uint32", value=2), r"sim.mrc_rng.has_uint32: 2 is outside 0\.\.1"),
        (entry("sim", "bodies", "version", value=-1), "sim.bodies.version: -1 is outside"),
        (entry("extra", value=1), "body: expected the keys"),
    ],
)
def test_a_signed_but_invalid_field_is_refused_in_one_line_naming_it(tmp_path: Path, edit, message: str) -> None:  # type: ignore[no-untyped-def]
    path = save(tmp_path)
    rewrite(path, edit)
    with pytest.raises(CheckpointError, match=message) as err:
        read_checkpoint(path, load_scenario("fleet"))
    assert str(err.value).startswith(f"--resume {path}: ") and "\n" not in str(err.value)
    assert len(str(err.value)) < 300


def test_occupant_kind_99_no_longer_crashes_a_resumed_supervisor(tmp_path: Path) -> None:
    """It resumed, and the supervisor's first step raised IndexError in the camera."""
    path = save(tmp_path)
    rewrite(path, entry("sim", "occupants", "kind", "data", 0, value=99))
    with pytest.raises(CheckpointError, match=r"sim.occupants.kind: differs from the scenario's"):
        Supervisor(load_scenario("fleet"), InProcessTransport(InProcessBus()), KEYS, resume=path, log=io.StringIO())


def _paths(obj: Any, at: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every path into a checkpoint body (dict keys and list indices; the first entries of a list)."""
    out = [at] if at else []
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _paths(v, (*at, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj[:5]):  # arrays hold hundreds of values
            out += _paths(v, (*at, i))
    return out


_GOOD: dict[str, str] = {}
_VALUES = st.one_of(
    st.integers(-(2**70), 2**70),
    st.integers(-3, 50),
    st.floats(allow_nan=False, allow_infinity=False),
    st.floats(-1.0, 400.0),
    st.text(max_size=20),
    st.text(min_size=301, max_size=400),
    st.none(),
    st.booleans(),
    st.lists(st.integers(-2, 20), max_size=4),
    st.just({"occupant": 1}),
)


@settings(max_examples=150, deadline=None)
@given(st.data())
def test_any_signed_mutation_is_refused_in_one_line_or_resumes_a_valid_run(data: st.DataObject) -> None:
    if not _GOOD:
        with tempfile.TemporaryDirectory() as tmp:
            path = save(Path(tmp))
            _GOOD.update(key=key_file(path).read_text(), text=path.read_text())
    good = json.loads(_GOOD["text"])
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "ck.json"
        key_file(path).write_text(_GOOD["key"])
        body = good["body"]
        at = data.draw(st.sampled_from(_paths(body)))
        parent: Any = body
        for k in at[:-1]:
            parent = parent[k]
        if isinstance(parent, dict) and data.draw(st.booleans()):
            del parent[at[-1]]
        else:
            parent[at[-1]] = data.draw(_VALUES)
        good["mac"] = CheckpointKey.of(path).mac(body)
        path.write_text(json.dumps(good))
        try:
            sim, step, _, _ = read_checkpoint(path, load_scenario("fleet"))
        except CheckpointError as exc:
            assert "\n" not in str(exc) and len(str(exc)) < 400
            return
        for _ in sim.mrc.run((), sim, max_steps=step + 3, resume=True):
            pass  # never a traceback
        again = Simulation(load_scenario("fleet"), seed=sim.seed)
        restore_sim(again, json.loads(json.dumps(sim_state(sim))))  # a state the checks accept


def test_the_key_file_is_private_kept_and_required(tmp_path: Path) -> None:
    path = save(tmp_path)
    key = key_file(path)
    assert stat.S_IMODE(key.stat().st_mode) == 0o600
    first = key.read_text()
    save(tmp_path, steps=41)
    assert key.read_text() == first  # kept: a resume verifies every later checkpoint with it
    key.unlink()
    with pytest.raises(CheckpointError) as err:
        read_checkpoint(path, load_scenario("fleet"))
    assert str(err.value) == f"--resume {path}: its key file {key} is missing: it cannot be verified " + (
        "(copy a checkpoint with its key file)"
    )
    key.write_text("0" * 64 + "\n")  # another key
    with pytest.raises(CheckpointError, match="signature mismatch"):
        read_checkpoint(path, load_scenario("fleet"))


def test_a_checkpoint_signed_with_the_supervisor_key_resumes_with_that_key_only(tmp_path: Path) -> None:
    ck, pair = tmp_path / "ck.json", KeyPair.load_or_create(tmp_path / "sup.key")
    _, first, _, _ = start("fleet", seed=6, checkpoint=ck, key=pair)
    first.wait_for_robots(1)
    part1 = lines(first.run(12))
    assert not key_file(ck).exists() and json.loads(ck.read_text())["signed_with"] == "supervisor-key"
    with pytest.raises(CheckpointError, match="signed with the supervisor's --key, not the key file beside it: resume"):
        read_checkpoint(ck, load_scenario("fleet"))
    with pytest.raises(CheckpointError, match="signature mismatch"):
        read_checkpoint(ck, load_scenario("fleet"), supervisor_key=KeyPair())
    _, second, _, _ = start("fleet", seed=1, resume=ck, key=KeyPair.load_or_create(tmp_path / "sup.key"))
    second.wait_for_robots(1)
    assert part1 + lines(second.run(30)) == lines(Simulation(load_scenario("fleet"), seed=6).run(30))


def test_another_version_is_refused(tmp_path: Path) -> None:
    path = save(tmp_path)
    data = json.loads(path.read_text())
    data["version"] = 3
    path.write_text(json.dumps(data))
    with pytest.raises(CheckpointError, match="version 3; this mrcps reads version 4"):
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


def test_a_resumed_run_continues_the_first_trace_without_the_lines_past_the_checkpoint(tmp_path: Path) -> None:
    ck, path = tmp_path / "ck.json", tmp_path / "t.jsonl"
    sim = Simulation(load_scenario("fleet"), seed=6)
    header = json.dumps(sim.trace_header(40))
    with path.open("w") as trace:
        trace.write(header + "\n")
        _, first, _, _ = start("fleet", seed=6, checkpoint=ck, checkpoint_every=7, trace=trace)
        first.wait_for_robots(1)
        run = first.run(40)
        for _ in range(17):  # steps 0..16: the last checkpoint is step 14, the trace holds two more
            next(run)
    assert path.read_text().count("\n") == 18
    _, second, _, _ = start("fleet", seed=1, resume=ck)
    assert continue_trace(path, second.step, second.sim) == 2
    with path.open("a") as trace:
        second.trace = trace
        second.wait_for_robots(1)
        list(second.run(40))
    assert path.read_text().splitlines() == [header, *(json.dumps(sim.trace_line(r)) for r in sim.run(40))]


def test_continuing_a_trace_of_another_run_or_a_short_one_is_refused_and_changes_nothing(tmp_path: Path) -> None:
    sim, _ = run_to("fleet", 3, 5)
    path = tmp_path / "t.jsonl"
    other = Simulation(load_scenario("fleet"), seed=4)
    text = (
        json.dumps(other.trace_header(10))
        + "\n"
        + "".join(json.dumps(other.trace_line(r)) + "\n" for r in other.run(10))
    )
    path.write_text(text)
    with pytest.raises(ConfigError, match=r"the trace of another run \(scenario 'fleet', seed 4\)"):
        continue_trace(path, 5, sim)
    mine = Simulation(load_scenario("fleet"), seed=3)
    path.write_text(
        json.dumps(mine.trace_header(10)) + "\n" + json.dumps(mine.trace_line(next(iter(mine.run(1))))) + "\n"
    )
    with pytest.raises(ConfigError, match=r"holds steps 0\.\.0 only, the checkpoint is at step 5"):
        continue_trace(path, 5, sim)
    assert path.read_text().count("\n") == 2
    empty = tmp_path / "new.jsonl"
    assert continue_trace(empty, 5, sim) == 0 and not empty.exists()


def test_continuing_a_fifo_as_the_trace_is_refused_unread(tmp_path: Path) -> None:
    """A FIFO given to ``--trace`` with ``--resume`` hung the resume; it is refused at once."""
    sim, _ = run_to("fleet", 3, 5)
    fifo = tmp_path / "t.fifo"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match=r"not a regular file \(a FIFO\)"):
        continue_trace(fifo, 5, sim)


@pytest.mark.network
@pytest.mark.slow
def test_resume_with_the_same_trace_path_gives_the_uninterrupted_runs_trace(tmp_path: Path) -> None:
    """A real supervisor and robot processes on loopback: SIGKILL the supervisor mid-run, resume it
    with the same --trace path; the file is the uninterrupted run's trace (it lost 82 of 202 lines
    to the resume's truncation, and could hold lines past the checkpoint that the resume repeats)."""
    pytest.importorskip("zenoh")
    from runtime.test_zenoh import free_port, spawn, wait_lines

    ep = f"tcp/127.0.0.1:{free_port()}"
    ck, trace = tmp_path / "ck.json", tmp_path / "t.jsonl"
    common = ["--listen", ep, "--steps", "150", "--step-timeout", "1", "--system", "tr", "--checkpoint", str(ck)]
    common += ["--checkpoint-every", "7", "--trace", str(trace)]
    first = spawn("supervisor", "fleet", *common, "--seed", "7", log=tmp_path / "s1.err")
    robots = [
        spawn(
            "robot", "--id", "1-4", "--connect", ep, "--system", "tr", "--rejoin-timeout", "60", log=tmp_path / "r.err"
        )
    ]
    second = None
    try:
        wait_lines(trace, 60)
        first.send_signal(signal.SIGKILL)
        first.communicate(timeout=30)
        step = json.loads(ck.read_text())["body"]["step"]
        before = trace.read_text().splitlines()
        assert len(before) >= step + 2  # the header and every line up to the checkpoint
        second = spawn("supervisor", "fleet", *common, "--resume", str(ck), log=tmp_path / "s2.err")
        second.communicate(timeout=120)
        assert robots[0].wait(timeout=30) == 0
    finally:
        for proc in [first, *robots, *([second] if second else [])]:
            if proc.poll() is None:
                proc.kill()
            proc.communicate()
    err = (tmp_path / "s2.err").read_text()
    assert second.returncode == 0, err
    past = len(before) - (step + 2)
    assert f"continuing the first run's trace after step {step} ({past} line" in err
    sim = Simulation(load_scenario("fleet"), seed=7)
    expected = [json.dumps(sim.trace_header(150)), *(json.dumps(sim.trace_line(r)) for r in sim.run(150))]
    assert trace.read_text().splitlines() == expected


def test_a_checkpoint_is_the_simulations_snapshot_and_nothing_else(tmp_path: Path) -> None:
    sim, last = run_to("fleet", 3, 40)
    given, default = tmp_path / "given.json", tmp_path / "default.json"
    key = CheckpointKey(b"k" * 32, "key-file")
    write_checkpoint(given, sim=sim, step=40, messages=last, absent=[], key=key)
    write_checkpoint(default, sim=sim, absent=[], key=key)  # the step and list are the system's
    assert given.read_bytes() == default.read_bytes()
    body = json.loads(default.read_text())["body"]
    state = sim_state(sim)
    assert (body["list"], body["step"]) == (state.pop("list"), state.pop("step")) == (last, 40)
    assert body["sim"] == state
    with pytest.raises(ValueError, match="another list than its system's"):
        write_checkpoint(default, sim=sim, step=39, messages=last, absent=[], key=key)
    with pytest.raises(ValueError, match="another list than its system's"):
        write_checkpoint(default, sim=sim, step=40, messages=last[1:], absent=[], key=key)

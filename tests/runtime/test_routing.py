"""Routing by segment, workers hosting many robots, batched posts, replayed absences, and the
runtime's input checks (issue 12 items 2-4, issue 13's runtime parts)."""

from __future__ import annotations

import io
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrcps.errors import ConfigError
from mrcps.mrc.program import load_program, parse_program
from mrcps.mrc.routing import reads, tag_count
from mrcps.mrc.tags import TagLayout
from mrcps.runtime.checkpoint import key_file
from mrcps.runtime.frames import decode_route, encode_batch, encode_route
from mrcps.runtime.processor import RobotProcessor
from mrcps.runtime.protocol import Keys
from mrcps.runtime.session import supervisor_frame
from mrcps.runtime.supervisor import Supervisor
from mrcps.runtime.transport import InProcessBus, InProcessTransport
from mrcps.runtime.worker import Worker
from mrcps.selection import Candidate
from mrcps.sim.scenario import load_scenario
from mrcps.sim.simulation import Simulation

KEYS = Keys("r")
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def lines(records) -> list[str]:  # type: ignore[no-untyped-def]
    return [json.dumps(r.to_json()) for r in records]


def workers_run(scenario: str, seed: int, groups: list[list[int]], steps: int, **kw: object):  # type: ignore[no-untyped-def]
    bus = InProcessBus()
    sup = Supervisor(
        load_scenario(scenario), InProcessTransport(bus), KEYS, seed=seed, log=io.StringIO(), step_timeout=2.0, **kw
    )  # type: ignore[arg-type]
    workers = [Worker(InProcessTransport(bus), KEYS, ids, log=io.StringIO()) for ids in groups]
    for w in workers:
        w.begin()
    sup.wait_for_robots(5)
    return bus, sup, workers


@pytest.mark.parametrize("scenario", ["fleet", "relay"])
def test_workers_hosting_many_robots_give_the_in_process_trace(scenario: str) -> None:
    n = Simulation(load_scenario(scenario)).n
    groups = [list(range(1, n // 2 + 1)), list(range(n // 2 + 1, n + 1))]
    bus, sup, workers = workers_run(scenario, 4, groups, 60)
    seen: list[str] = []
    InProcessTransport(bus).subscribe(KEYS.key("worker", "**"), lambda k, p: seen.append(k))
    got = lines(sup.run(60))
    assert got == lines(Simulation(load_scenario(scenario), seed=4).run(60))
    # one batched post per worker per step (a list sent again is answered again: at least that many)
    assert sorted(set(seen)) == [KEYS.key("worker", g[0], "post") for g in groups]
    assert 2 * 60 <= len(seen) <= 2 * 60 + 10
    assert all(p.steps == 60 for w in workers for p in w.procs.values())


def test_each_batch_receives_only_the_segments_its_programs_read() -> None:
    bus, sup, _ = workers_run("fleet-nolock", 2, [[1, 2], [3, 4]], 20)
    layout = sup.sim.layout
    routed: dict[str, list[int]] = {}
    whole: list[int] = []

    def keep(key: str, payload: bytes) -> None:
        body = payload[4 + 20 * int.from_bytes(payload[:4], "big") :]
        _, total, rows = decode_route(body, KEYS.system, layout.width)
        routed.setdefault(key, []).extend(int(v) for v in rows[:, 0])
        assert total >= len(rows)

    observer = InProcessTransport(bus)
    observer.subscribe(KEYS.key("route", "*"), keep)
    observer.subscribe(KEYS.list, lambda k, p: whole.extend(int(m, 2) for m in sup.last))
    list(sup.run(20))
    for key, robots in ((KEYS.key("route", 1), [1, 2]), (KEYS.key("route", 3), [3, 4])):
        need = np.zeros(tag_count(layout), dtype=bool)
        for k in robots:
            need |= reads(sup.sim.mrc.sets[k - 1], layout)
            need[k << 2 : (k << 2) + 4] = True
        got = routed[key]
        assert got and all(need[m >> layout.payload] for m in got)
        # every message of those segments was routed, and other robots' private segments were not
        assert {m for m in whole if need[m >> layout.payload]} <= set(got)
    others = [m for m in routed[KEYS.key("route", 1)] if (m >> layout.payload) >> 2 in (3, 4)]
    assert others == []


def test_an_observer_gets_the_whole_list_on_one_key() -> None:
    bus, sup, _ = workers_run("fleet", 3, [[1, 2, 3, 4]], 10)
    frames: list[bytes] = []
    InProcessTransport(bus).subscribe(KEYS.list, lambda k, p: frames.append(p))
    records = list(sup.run(10))
    from mrcps.runtime.frames import decode_list

    for payload, record in zip(frames, records, strict=False):
        step, values = decode_list(payload[4:], KEYS.system, sup.sim.layout.width)
        assert step == record.step and sorted(values) == sorted(int(m, 2) for m in record.messages)


@settings(max_examples=40, deadline=None)
@given(st.data())
def test_routing_keeps_exactly_the_productions_each_robot_satisfies(data: st.DataObject) -> None:
    """Matching a set against only the messages of its reads gives what it satisfies on the whole list."""
    layout = TagLayout(robots=4, payload=9)
    program = load_program(EXAMPLES / "clyde.prs").combine(load_program(EXAMPLES / "chaser.prs"))
    k = data.draw(st.integers(1, 4))
    ps = program.compile(layout, k)
    messages = data.draw(st.lists(st.integers(0, (1 << layout.width) - 1), max_size=40, unique=True))
    need = reads(ps, layout)
    routed = [m for m in messages if need[m >> layout.payload]]
    full = [i for i, p in enumerate(ps.productions) if messages and p.satisfied_by(messages)]
    part = [i for i, p in enumerate(ps.productions) if messages and p.satisfied_by(routed)]
    assert full == part


def test_reads_cover_negated_conditions() -> None:
    layout = TagLayout(robots=3, payload=3)
    ps = parse_program("~@2.posted:***, 00*** / 10001\n").compile(layout, 1)
    tags = np.flatnonzero(reads(ps, layout)).tolist()
    assert tags == [1 << 2, (2 << 2) | 3]  # its own external, and robot 2's posted segment read negated


def test_routed_frames_round_trip_at_any_width() -> None:
    for width in (14, 64, 70, 130):
        words = -(-width // 64)
        rng = np.random.default_rng(width)
        rows = rng.integers(0, 1 << 62, size=(5, words), dtype=np.uint64)
        top = width - 64 * (words - 1)
        rows[:, 0] &= np.uint64((1 << top) - 1) if top < 64 else np.uint64((1 << 64) - 1)
        step, total, back = decode_route(encode_route("s", 3, width, 9, rows), "s", width)
        assert step == 3 and total == 9 and np.array_equal(back, rows)


def test_a_forged_section_in_a_batch_is_refused_and_the_others_count() -> None:
    bus, sup, workers = workers_run("fleet", 5, [[1, 2], [3, 4]], 3)
    log = sup.log
    attacker = InProcessTransport(bus)
    where = KEYS.key("worker", 1, "post")
    p1, p2 = workers[0].procs[1], workers[0].procs[2]

    def forge(key: str, payload: bytes) -> None:  # a batch with robot 2's real nonce and a guessed key
        if key == KEYS.key("route", 1):
            body = payload[4 + 20 * int.from_bytes(payload[:4], "big") :]
            step, _, _ = decode_route(body, KEYS.system, sup.sim.layout.width)
            forged = Candidate(int("10" + "01" + "000000101", 2), 0, 1.0, 1 << 32)
            sections = [(2, p2.nonce, b"guess" * 7, [forged], ""), (1, p1.nonce, b"guess" * 7, [], "")]
            attacker.put(where, encode_batch(KEYS.system, step + 1, 1, sup.sim.layout.width, where, sections))

    attacker.subscribe(KEYS.key("route", 1), forge)
    got = lines(sup.run(3))
    assert got == lines(Simulation(load_scenario("fleet"), seed=5).run(3))
    assert "refused a post from robot 2: not signed by its live session" in log.getvalue()  # type: ignore[attr-defined]
    assert sup.absent_log == []


def test_resume_with_replayed_absences_reproduces_the_run(tmp_path: Path) -> None:
    ck, ck10, trace_path = tmp_path / "ck.json", tmp_path / "ck10.json", tmp_path / "a.jsonl"
    with trace_path.open("w") as trace:
        bus, first, workers = workers_run("fleet-nolock", 2, [[1], [2], [3], [4]], 40, checkpoint=ck, trace=trace)
        first.step_timeout = 0.05
        stalled = workers[2]
        run = first.run(40)
        subs = []
        for record in run:
            if record.step == 6:  # robot 3 stops answering ...
                subs = [(e, h) for e, h in bus._subs if getattr(h, "__self__", None) is stalled]
                bus._subs = [x for x in bus._subs if x not in subs]
            if record.step == 10:
                shutil.copy(ck, ck10)
                shutil.copy(key_file(ck), key_file(ck10))  # a checkpoint is verified with its key file
            if record.step == 20:  # ... and answers again
                bus._subs += subs
    recorded = trace_path.read_text().splitlines()
    assert any('"absent"' in x for x in recorded[11:21]) and not any('"absent"' in x for x in recorded[25:])
    resumed_path = tmp_path / "b.jsonl"
    with resumed_path.open("w") as trace:
        bus2 = InProcessBus()
        second = Supervisor(
            load_scenario("fleet-nolock"),
            InProcessTransport(bus2),
            KEYS,
            resume=ck10,
            replay=trace_path,
            trace=trace,
            log=io.StringIO(),
            step_timeout=2.0,
        )
        w = Worker(InProcessTransport(bus2), KEYS, [1, 2, 3, 4], log=io.StringIO())
        w.begin()
        second.wait_for_robots(5)
        list(second.run(40))
    assert resumed_path.read_text().splitlines() == recorded[11:]
    assert second.absent_log == first.absent_log


def test_a_replayed_trace_that_is_not_a_trace_is_one_clear_error(tmp_path: Path) -> None:
    bad = tmp_path / "t.jsonl"
    bad.write_text('{"step": 1}\n{"step": 2, "absent": [{"robot": 9, "reason": "x"}]}\n')
    with pytest.raises(ConfigError, match=r"t.jsonl:2: an absence needs a robot in 1..4"):
        Supervisor(load_scenario("fleet"), InProcessTransport(InProcessBus()), KEYS, replay=bad)


def test_the_supervisor_refuses_an_empty_program(tmp_path: Path) -> None:
    (tmp_path / "empty.prs").write_text("width 5\n")
    scenario = tmp_path / "s.toml"
    scenario.write_text(
        '[scenario]\nname = "x"\nsteps = 5\n[[robot]]\nname = "bot"\nprogram = "empty.prs"\ncount = 2\n'
    )
    with pytest.raises(ConfigError, match=r"empty.prs.*no productions"):
        Supervisor(load_scenario(scenario), InProcessTransport(InProcessBus()), KEYS)


def test_the_supervisor_refuses_a_program_that_is_not_a_file() -> None:
    sim = Simulation(load_scenario("fleet"))
    spec = sim.mrc.specs[0]
    from dataclasses import replace

    from mrcps.runtime.supervisor import _program_files

    with pytest.raises(ConfigError, match="not read from a file"):
        _program_files(replace(spec, program=parse_program("00011 / 10000\n")))
    with pytest.raises(ConfigError, match="controller"):
        _program_files(replace(spec, controller="random"))


def test_a_bad_welcome_is_reported_by_the_robot_processor() -> None:
    bus = InProcessBus()
    log = io.StringIO()
    p = RobotProcessor(InProcessTransport(bus), KEYS, 1, log=log)
    p.begin()
    attacker = InProcessTransport(bus)
    where = KEYS.robot(1, "welcome")
    attacker.put(where, b"\x00")
    attacker.put(where, supervisor_frame({1: b"k"}, where, json.dumps({"nonce": p.nonce, "accepted": True}).encode()))
    text = log.getvalue()
    assert "robot 1: refused a bad welcome frame (1 so far)" in text and not p.welcomed.is_set()
    assert len(text.splitlines()) == 1  # then counted, not printed every time


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--steps", "-1"], "--steps: expected a number of steps >= 0"),
        (["--step-timeout", "0"], "--step-timeout: expected a finite positive number of seconds"),
        (["--step-timeout", "inf"], "--step-timeout: expected a finite positive number of seconds"),
        (["--join-timeout", "nan"], "--join-timeout: expected a finite positive number of seconds"),
    ],
)
def test_supervisor_options_are_checked(argv: list[str], message: str, capsys) -> None:  # type: ignore[no-untyped-def]
    from mrcps.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["supervisor", "fleet", "--listen", "tcp/127.0.0.1:0", *argv])
    assert exc.value.code == 2 and message in capsys.readouterr().err


@pytest.mark.parametrize("where", ["missing/x.jsonl", "dir"])
def test_an_unwritable_trace_is_refused_before_the_run(tmp_path: Path, where: str, capsys) -> None:  # type: ignore[no-untyped-def]
    from mrcps.cli import main

    (tmp_path / "dir").mkdir()
    code = main(["supervisor", "fleet", "--listen", "tcp/127.0.0.1:0", "--trace", str(tmp_path / where)])
    err = capsys.readouterr().err
    assert code == 2 and "--trace: cannot write" in err and len(err.strip().splitlines()) == 1
    assert "waiting for" not in err  # refused before anything ran

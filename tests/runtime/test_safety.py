"""The distributed runtime against its own network (issue 12, item 7), over the in-process bus.

Each test sends what an attacker on the bus can send: frames of any bytes, keys under aliases,
forged liveliness tokens, joins for live slots, unsigned supervisor frames.
"""

from __future__ import annotations

import io
import math
import time

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mrcps.errors import ConfigError
from mrcps.runtime.frames import encode_batch
from mrcps.runtime.processor import RobotProcessor
from mrcps.runtime.protocol import MAX_FRAME, FrameError, canonical_id, decode, encode
from mrcps.runtime.session import (
    KeyPair,
    open_robot_frame,
    open_supervisor_frame,
    read_public,
    robot_frame,
    supervisor_frame,
)
from mrcps.runtime.supervisor import MAX_QUEUED_EVENTS, Supervisor
from mrcps.runtime.transport import InProcessBus, InProcessTransport
from mrcps.sim.scenario import load_scenario
from mrcps.sim.simulation import Simulation
from runtime.test_inprocess import KEYS, lines, start

HOSTILE = [
    b"1" * 5000,  # an integer over Python's 4,300-digit limit
    b"[" * 100000,  # deeper than the recursion limit
    b'{"a":' * 50000,
    b"\xff\xfe",
    b"",
    b"[]",
    b'{"step": 1e999}',
    b'{"robot": 1, "nonce": {"x": 1}, "dh": [1]}',
    b"\x00\x00\x00\xff" + b"x" * 40,
]


def expected(scenario: str, seed: int, steps: int) -> list[str]:
    return lines(Simulation(load_scenario(scenario), seed=seed).run(steps))


@pytest.mark.parametrize("payload", HOSTILE)
def test_decoding_any_bytes_gives_a_refusal_never_another_exception(payload: bytes) -> None:
    try:
        obj = decode(payload)
    except FrameError:
        return
    assert isinstance(obj, dict)


@given(st.binary(max_size=300))
def test_decoding_is_total(payload: bytes) -> None:
    try:
        decode(payload)
        open_supervisor_frame(1, b"k", "w", payload)
    except FrameError:
        pass


def test_an_oversized_frame_is_refused_before_parsing() -> None:
    with pytest.raises(FrameError, match="over the"):
        decode(b" " * (MAX_FRAME + 1))


def test_robot_ids_in_keys_are_canonical() -> None:
    assert [canonical_id(t) for t in ("2", "02", "+2", " 2", "2_", "0", "-1", "١", "10")] == [
        2,
        None,
        None,
        None,
        None,
        None,
        None,
        None,
        10,
    ]


def test_the_acl_and_key_parsing_agree_on_robot_ids() -> None:
    from mrcps.runtime.cli import _acl

    acl = _acl(KEYS, {"robot2": "a", "robot02": "b", "robot+3": "c", "robot10": "d", "admin": "e"})
    # every user gets an entry (default-deny): a robot user its own robot's keys, any other nothing
    assert {user for user, keys in acl.items() if keys} == {"robot2", "robot10"}
    assert acl["robot2"][:2] == ["mrcps/t/robot/2/join", "mrcps/t/robot/2/post"]
    assert acl["robot02"] == acl["robot+3"] == acl["admin"] == []


def test_hostile_frames_on_every_robot_key_change_nothing() -> None:
    bus, sup, _, log = start("fleet", seed=4)
    attacker = InProcessTransport(bus)
    for payload in HOSTILE:
        for what in ("join", "post"):
            for k in ("1", "02", "9", "x"):
                attacker.put(KEYS.robot(k, what), payload)
    sup.wait_for_robots(1)
    assert lines(sup.run(30)) == expected("fleet", 4, 30)
    assert sup.absent_log == [] and sup.refused_frames > 0
    assert "Traceback" not in log.getvalue()


def test_a_post_or_join_under_an_alias_of_a_robot_id_is_refused() -> None:
    bus, sup, procs, log = start("fleet", seed=1)
    sup.wait_for_robots(1)
    attacker = InProcessTransport(bus)
    where = KEYS.robot("02", "post")
    attacker.put(where, robot_frame(procs[2].key or b"", where, encode({"step": 1})))
    attacker.put(KEYS.robot("02", "join"), b"\0" * 32 + encode({"robot": 2, "nonce": "x", "dh": KeyPair().public_hex}))
    for _ in range(3):
        sup._drain(0.01)
    assert log.getvalue().count("refused a post frame on 'mrcps/t/robot/02/post': unknown robot id") == 1
    assert "refused a join frame on 'mrcps/t/robot/02/join': unknown robot id" in log.getvalue()
    assert sup.accepted[2] == procs[2].nonce


def test_liveliness_tokens_under_aliases_or_forged_change_nothing() -> None:
    bus, sup, procs, _log = start("fleet", seed=4)
    sup.wait_for_robots(1)
    attacker = InProcessTransport(bus)
    run = sup.run(40)
    records = [next(run) for _ in range(10)]
    for key in (KEYS.alive("02", procs[2].nonce), KEYS.alive(2, procs[2].nonce), KEYS.alive(3, "other")):
        attacker.declare_token(key).undeclare()  # the real session's token key, withdrawn by someone else
    claim = RobotProcessor(InProcessTransport(bus), KEYS, 2, log=io.StringIO())
    claim.begin()  # and a takeover attempt right after
    records += list(run)
    assert lines(records) == expected("fleet", 4, 40)
    assert sup.absent_log == [] and claim.refusal == "robot 2 is already live"
    assert sup.accepted[2] == procs[2].nonce


def test_a_post_with_the_public_nonce_but_without_the_session_key_is_refused() -> None:
    bus, sup, procs, log = start("fleet", seed=5)
    sup.wait_for_robots(1)
    attacker = InProcessTransport(bus)

    def forge(key: str, payload: bytes) -> None:  # races every list with a forged post for robot 2
        step = int.from_bytes(payload[4 + 20 * 4 + 12 : 4 + 20 * 4 + 20], "little") + 1  # the header's step
        body = {"step": step, "robot": 2, "nonce": procs[2].nonce, "fired": [], "candidates": []}
        where = KEYS.robot(2, "post")
        attacker.put(where, robot_frame(b"guessed", where, encode(body)))
        attacker.put(where, b"\0" * 32 + encode(body))

    attacker.subscribe(KEYS.list, forge)
    assert lines(sup.run(20)) == expected("fleet", 5, 20)
    assert "refused a post from robot 2: bad tag: not signed by the live session" in log.getvalue()


def test_processors_accept_supervisor_frames_only_when_signed_with_their_session_key() -> None:
    bus, sup, procs, _ = start("fleet", seed=1)
    sup.wait_for_robots(1)
    attacker = InProcessTransport(bus)
    attacker.put(KEYS.end, b"x")
    attacker.put(KEYS.end, supervisor_frame({1: b"guess", 2: b"guess"}, KEYS.end, encode({"step": 1})))
    for k in procs:  # each processor's routed list
        where = KEYS.key("route", k)
        attacker.put(where, encode({"step": 0, "width": 14, "messages": []}))
        attacker.put(where, supervisor_frame({j: b"g" for j in procs}, where, encode({"step": 0, "messages": []})))
    assert not any(p.ended.is_set() for p in procs.values())
    assert all(p.steps == 0 and p.refused_lists == 1 and p.worker.refused_routes == 2 for p in procs.values())
    where = KEYS.robot(1, "welcome")
    attacker.put(where, supervisor_frame({}, where, encode({"robot": 1, "nonce": procs[1].nonce, "accepted": True})))
    assert procs[1].key is not None and procs[1].refusal is None  # a forged welcome changes nothing either


def test_session_keys_agree_and_tags_bind_the_key_expression() -> None:
    a, b = KeyPair(), KeyPair()
    ka, kb = a.session_key(b.public_hex, "s/1/n"), b.session_key(a.public_hex, "s/1/n")
    assert ka == kb and a.session_key(b.public_hex, "s/2/n") != ka
    frame = robot_frame(ka, "mrcps/s/robot/1/post", b"body")
    assert open_robot_frame(kb, "mrcps/s/robot/1/post", frame) == b"body"
    with pytest.raises(FrameError, match="bad tag"):
        open_robot_frame(kb, "mrcps/s/robot/2/post", frame)
    with pytest.raises(FrameError, match="outside the group"):
        a.session_key(format(1, "0512x"), "x")


@pytest.mark.parametrize("value", [math.inf, math.nan, 0, -1])
def test_step_timeouts_must_be_finite_and_positive(value: float) -> None:
    with pytest.raises(ConfigError, match="finite positive"):
        Supervisor(load_scenario("fleet"), InProcessTransport(InProcessBus()), KEYS, step_timeout=value)


@pytest.mark.parametrize("value", ["inf", "nan", "0", "-1", "x"])
def test_the_command_line_refuses_a_step_timeout_that_is_not_finite_and_positive(value: str, capsys) -> None:  # type: ignore[no-untyped-def]
    from mrcps.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["supervisor", "fleet", "--listen", "tcp/127.0.0.1:0", "--step-timeout", value])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--step-timeout" in err and "Traceback" not in err


def test_the_event_queue_is_bounded() -> None:
    bus, sup, _, _ = start("fleet", seed=1, robots=[])
    attacker = InProcessTransport(bus)
    attacker.put(KEYS.robot(1, "post"), b" " * (MAX_FRAME + 1))
    for _ in range(MAX_QUEUED_EVENTS + 100):
        attacker.put(KEYS.robot(1, "post"), b"x")
    assert sup._events.qsize() <= MAX_QUEUED_EVENTS and sup.dropped_events == 101
    while not sup._events.empty():
        sup._drain(0)
    assert sup._queued_bytes == 0


def test_refusal_lines_are_rate_limited_and_never_echo_the_frame() -> None:
    bus, sup, _, log = start("fleet", seed=1, robots=[])
    attacker = InProcessTransport(bus)
    big = encode({"robot": 1, "nonce": "n" * 60, "dh": "7" * 100000})
    windows = {int(time.monotonic())}
    for _ in range(500):
        attacker.put(KEYS.robot(1, "join"), b"\0" * 32 + big)
    while not sup._events.empty():
        sup._drain(0)
        windows.add(int(time.monotonic()))
    text = log.getvalue().splitlines()
    # the join key's rate limit (a burst of 8) drops the rest before they are queued
    assert sup.refused_frames + sup.dropped_events == 500 and 0 < sup.refused_frames <= 8
    # at most 10 lines (and one "... more" line) per one-second window the refusals spanned
    assert len(text) <= 11 * len(windows) < 500 and max(map(len, text)) <= 300


def test_a_stalled_robot_is_told_why_it_is_refused_and_rejoins() -> None:
    bus, sup, procs, log = start("fleet-nolock", seed=3)
    sup.wait_for_robots(1)
    run = sup.run(60)
    for _ in range(10):
        next(run)
    p3 = procs[3]
    subs = [(e, h) for e, h in bus._subs if getattr(h, "__self__", None) in (p3, p3.worker)]
    bus._subs = [s for s in bus._subs if s not in subs]  # robot 3 stalls ...
    p3._token.undeclare()  # ... past its lease: its liveliness token goes away
    for _ in range(3):
        next(run)
    assert sup.accepted.get(3) is None
    old = p3.nonce
    bus._subs += subs  # it wakes up and posts with its old session
    records = list(run)
    assert "told it to join again" in log.getvalue()
    # list 9 was answered as soon as it went out: robot 3's session ends at the gather after it
    assert "marked absent at step 10: its processor died (liveliness lost)" in p3.log.getvalue()  # type: ignore[attr-defined]
    assert p3.nonce != old and sup.accepted[3] == p3.nonce
    assert any(lbl.startswith("bot3.") for r in records[-20:] for lbl in r.fired)


def test_processors_rejoin_a_resumed_supervisor_and_the_trace_joins_without_a_gap(tmp_path) -> None:  # type: ignore[no-untyped-def]
    ck = tmp_path / "ck"
    bus, first, procs, _ = start("fleet", seed=6, checkpoint=ck)
    for p in procs.values():
        p.END_GRACE = 0.05  # type: ignore[misc]
    first.wait_for_robots(1)
    run = first.run(50)
    part1 = lines(next(run) for _ in range(21))
    first.close()  # the supervisor dies mid-run (its liveliness token goes away, no end is sent)
    second = Supervisor(
        load_scenario("fleet"), InProcessTransport(bus), KEYS, resume=ck, log=io.StringIO(), step_timeout=0.05
    )
    second.wait_for_robots(10)
    part2 = lines(second.run(50))
    assert part1 + part2 == expected("fleet", 6, 50)
    assert all("the supervisor is gone; joining again" in p.log.getvalue() for p in procs.values())  # type: ignore[attr-defined]


def test_processors_give_up_cleanly_when_no_supervisor_comes_back() -> None:
    _bus, sup, procs, _ = start("fleet", seed=6)
    for p in procs.values():
        p.END_GRACE, p.rejoin_timeout = 0.05, 0.3  # type: ignore[misc]
    sup.wait_for_robots(1)
    run = sup.run(50)
    for _ in range(4):
        next(run)
    sup.close()  # it dies mid-run and nothing answers the joins
    deadline = time.monotonic() + 10
    while not all(p.lost.is_set() for p in procs.values()) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert all(p.lost.is_set() for p in procs.values())


def test_a_plus_in_a_program_file_name_is_an_error_not_zero_productions(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from runtime.test_inprocess import BID_PROGRAM

    (tmp_path / "a+b.prs").write_text(BID_PROGRAM)
    (tmp_path / "s.toml").write_text(
        '[scenario]\nname = "plus"\n[world]\ngrid = [2, 2]\nrats = 2\n'
        '[[robot]]\nname = "bot"\nprogram = "a+b.prs"\ncount = 1\n'
    )
    with pytest.raises(ConfigError, match=r"'\+' joins combined programs"):
        Supervisor(load_scenario(tmp_path / "s.toml"), InProcessTransport(InProcessBus()), KEYS)


def _adversarial(rng: np.random.Generator, procs: dict[int, RobotProcessor], step: int) -> list[tuple[str, bytes]]:
    """One of each kind of hostile frame (the categories of issue 12)."""
    k = int(rng.integers(1, 5))
    p = procs[k]
    body = {"step": step + 1, "robot": k, "nonce": p.nonce, "fired": [], "candidates": [["0" * 13 + "1", 0, 1.0, 0]]}
    post = KEYS.robot(k, "post")
    noise = rng.bytes(int(rng.integers(0, 64)))
    return [
        (post, noise),
        (post, HOSTILE[int(rng.integers(0, len(HOSTILE)))]),
        (post, robot_frame(rng.bytes(32), post, encode(body))),  # the public nonce, a guessed key
        (post, b"\0" * 32 + encode(body)),
        (KEYS.robot(f"0{k}", "post"), robot_frame(p.key or b"", KEYS.robot(f"0{k}", "post"), encode(body))),
        (KEYS.robot(k, "join"), b"\0" * 32 + encode({"robot": k, "nonce": "evil", "dh": KeyPair().public_hex})),
        (KEYS.robot(k, "join"), noise),
        (KEYS.robot("1" * 6000, "join"), noise),
        (KEYS.list, noise),
        (KEYS.list, supervisor_frame({k: rng.bytes(32)}, KEYS.list, encode({"step": step, "messages": []}))),
        (KEYS.end, noise),
        (KEYS.robot(k, "notice"), supervisor_frame({k: b"x"}, "", encode({"nonce": p.nonce, "reason": "x"}))),
        (KEYS.robot(k, "welcome"), noise),
        (KEYS.key("route", k), noise),
        (KEYS.key("route", k), supervisor_frame({k: rng.bytes(32)}, KEYS.key("route", k), noise)),
        (KEYS.key("worker", k, "post"), noise),
        (  # a batched post with the public nonce and a guessed key
            KEYS.key("worker", k, "post"),
            encode_batch("t", step + 1, k, 14, KEYS.key("worker", k, "post"), [(k, p.nonce, rng.bytes(32), [], "")]),
        ),
    ]


@pytest.mark.slow
def test_ten_thousand_hostile_frames_during_a_run_leave_the_trace_unchanged() -> None:
    bus, sup, procs, _log = start("fleet", seed=8)
    sup.wait_for_robots(1)
    attacker = InProcessTransport(bus)
    rng = np.random.default_rng(12)
    sent = {"frames": 0, "busy": 0}
    seen: list[bytes] = []

    def attack(key: str, payload: bytes) -> None:
        if sent.get("busy"):
            return  # its own forged lists
        sent["busy"] = 1
        step = sup.step
        frames = [f for _ in range(6) for f in _adversarial(rng, procs, step)]
        if seen:  # replays of real frames seen earlier on the bus
            frames.append((KEYS.robot(1, "post"), seen[int(rng.integers(0, len(seen)))]))
        for where, frame in frames:
            attacker.put(where, frame)
        t = attacker.declare_token(KEYS.alive(int(rng.integers(1, 5)), procs[int(rng.integers(1, 5))].nonce))
        t.undeclare()
        attacker.declare_token(KEYS.alive("02", procs[2].nonce)).undeclare()
        sent["frames"] += len(frames) + 2
        sent["busy"] = 0

    attacker.subscribe(KEYS.list, attack)
    attacker.subscribe(KEYS.robot(1, "post"), lambda k, p: seen.append(p) if len(seen) < 50 else None)
    got = lines(sup.run(130))
    assert sent["frames"] >= 10_000
    assert got == expected("fleet", 8, 130)
    assert sup.absent_log == [] and sup.refused_frames >= 5_000
    assert all(not p.ended.is_set() or p.steps == 130 for p in procs.values())


def test_a_robot_pinned_to_the_supervisor_key_joins_no_other_supervisor(tmp_path) -> None:  # type: ignore[no-untyped-def]
    key = KeyPair.load_or_create(tmp_path / "sup.key")
    assert (tmp_path / "sup.key").stat().st_mode & 0o777 == 0o600
    public = read_public(tmp_path / "sup.key.pub")
    bus = InProcessBus()
    impostor = Supervisor(
        load_scenario("fleet"), InProcessTransport(bus), KEYS, seed=4, log=io.StringIO(), step_timeout=0.05
    )
    real = Supervisor(
        load_scenario("fleet"), InProcessTransport(bus), KEYS, seed=4, log=io.StringIO(), step_timeout=0.05, key=key
    )
    procs = [
        RobotProcessor(InProcessTransport(bus), KEYS, k, log=io.StringIO(), supervisor_key=public) for k in range(1, 5)
    ]
    for p in procs:
        p.begin()
    # the impostor answers first (it is drained first)
    while not impostor._events.empty():
        impostor._drain(0)
    assert not any(p.welcomed.is_set() for p in procs)  # its welcomes are ignored
    real.wait_for_robots(1)
    assert all(p.welcomed.is_set() and p.refusal is None for p in procs)
    assert lines(real.run(20)) == expected("fleet", 4, 20)
    again = KeyPair.load_or_create(tmp_path / "sup.key")
    assert again.public_hex == public


def test_a_bad_supervisor_key_file_is_one_clear_error(tmp_path) -> None:  # type: ignore[no-untyped-def]
    (tmp_path / "k").write_text("not a key\n")
    with pytest.raises(ConfigError, match="is not a supervisor key"):
        KeyPair.load_or_create(tmp_path / "k")
    with pytest.raises(ConfigError, match="is not a supervisor public key"):
        read_public(tmp_path / "k")

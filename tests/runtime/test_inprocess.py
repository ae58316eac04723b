"""Supervisor and robot processors over the in-process bus: equivalence, faults, frames, resume."""

from __future__ import annotations

import io
import json

import pytest

from mrcps.runtime.frames import decode_list, encode_post
from mrcps.runtime.processor import RobotProcessor
from mrcps.runtime.protocol import Keys, encode
from mrcps.runtime.session import robot_frame
from mrcps.runtime.supervisor import Supervisor
from mrcps.runtime.transport import InProcessBus, InProcessTransport, key_matches
from mrcps.selection import Candidate
from mrcps.sim.scenario import load_scenario
from mrcps.sim.simulation import Simulation

KEYS = Keys("t")
OWN = int("00101000000001", 2)  # a message robot 1 of the fleet may post (its internal segment)


def lines(records) -> list[str]:  # type: ignore[no-untyped-def]
    return [json.dumps(r.to_json()) for r in records]


def start(scenario: str, seed: int = 1, robots: list[int] | None = None, **kw: object):  # type: ignore[no-untyped-def]
    bus = InProcessBus()
    log = io.StringIO()
    sup = Supervisor(
        load_scenario(scenario), InProcessTransport(bus), KEYS, seed=seed, log=log, step_timeout=0.05, **kw
    )  # type: ignore[arg-type]
    procs = {}
    for k in robots if robots is not None else range(1, sup.n + 1):
        p = RobotProcessor(InProcessTransport(bus), KEYS, k, log=io.StringIO())
        p.begin()
        procs[k] = p
    return bus, sup, procs, log


def test_key_expressions() -> None:
    assert key_matches("mrcps/t/robot/*/post", "mrcps/t/robot/3/post")
    assert not key_matches("mrcps/t/robot/*/post", "mrcps/t/robot/3/4/post")
    assert key_matches("mrcps/t/alive/**", "mrcps/t/alive/3/abc")


def test_distributed_trace_equals_in_process() -> None:
    _, sup, _, _ = start("fleet", seed=4)
    sup.wait_for_robots(1)
    distributed = lines(sup.run(80))
    sim = Simulation(load_scenario("fleet"), seed=4)
    assert distributed == lines(sim.run(80))
    assert sup.sim.metrics_json() == sim.metrics_json()


def test_a_dead_processor_is_marked_absent_halts_and_can_rejoin() -> None:
    bus, sup, procs, log = start("fleet-nolock", seed=2)
    sup.wait_for_robots(1)
    run = sup.run(60)
    for _ in range(21):
        next(run)
    procs[2].transport.close()  # its liveliness token goes away
    bus._subs = [(e, h) for e, h in bus._subs if getattr(h, "__self__", None) not in (procs[2], procs[2].worker)]
    for _ in range(10):
        rec = next(run)
    assert sup.sim.mrc.robots[1].state.motion is None
    assert all(not lbl.startswith("bot2.") for lbl in rec.fired)
    # list 20 went out as soon as it was made (the in-process bus delivers at once), so robot 2 had
    # answered it before it died: its post for step 21 counts, it is absent from step 22
    assert "robot 2 (bot2) marked absent at step 21: its processor died" in log.getvalue()
    again = RobotProcessor(InProcessTransport(bus), KEYS, 2, log=io.StringIO())
    again.begin()
    rest = list(run)
    assert any(lbl.startswith("bot2.") for r in rest for lbl in r.fired) or again.steps > 0
    assert "robot 2 (bot2) joined" in log.getvalue().split("marked absent")[1]


def test_a_stalled_processor_is_marked_absent_and_the_others_go_on() -> None:
    bus, sup, procs, log = start("fleet-nolock", seed=3)
    sup.wait_for_robots(1)
    bus._subs = [
        (e, h) for e, h in bus._subs if getattr(h, "__self__", None) not in (procs[3], procs[3].worker)
    ]  # 3 stops answering
    records = list(sup.run(15))
    assert len(records) == 16
    assert "robot 3 (bot3) marked absent at step 0: stalled: no post for step 1 within 0.05 s" in log.getvalue()
    assert all(k in sup.live for k in (1, 2, 4)) and 3 not in sup.live


def test_second_process_claiming_a_live_id_is_refused() -> None:
    bus, sup, _, log = start("fleet", seed=1)
    sup.wait_for_robots(1)
    impostor = RobotProcessor(InProcessTransport(bus), KEYS, 1, log=io.StringIO())
    impostor.begin()
    for _ in range(5):
        sup._drain(0.01)
    assert impostor.refusal == "robot 1 is already live"
    assert "refused a second process claiming robot 1: robot 1 is already live" in log.getvalue()
    assert sup.accepted[1] != impostor.nonce


@pytest.mark.parametrize(
    ("mutate", "reason"),
    [
        (lambda f: f.update(step=f["step"] - 1), "stale step"),
        (lambda f: f.update(step=f["step"] + 5), "future step"),
        (lambda f: f.update(nonce="00000000000000ff"), "unknown session"),
        (lambda f: f.update(candidates=[(1 << 14, 0, 1.0, 0)]), "is not a 14-bit message"),
        (lambda f: f.update(width=13), "messages of 13 bits, the system's are 14"),
        (lambda f: f.update(candidates=[(int("01000000000000", 2), 0, 1.0, 0)]), "in robot 2's external segment"),
        (lambda f: f.update(candidates=[(int("00000100010000", 2), 0, 1.0, 0)]), "in the global segment"),
        (lambda f: f.update(candidates=[(int("00100000000111", 2), 0, 1.0, 0)]), "in its external segment"),
        (lambda f: f.update(system="other"), "another system"),
        (lambda f: f.update(robot=3), "claims to come from robot 3"),
        (lambda f: f.update(candidates=[(OWN, 0, 1.0, 2 << 32)]), "not one of robot 1's productions"),
        (lambda f: f.update(candidates=[(OWN, 1 << 62, 1.0, 0)]), "priority of"),
        (lambda f: f.update(candidates=[(OWN, 0, float("nan"), 0)]), "must be a finite number"),
    ],
)
def test_malformed_posts_are_refused_and_never_reach_the_list(mutate, reason: str) -> None:  # type: ignore[no-untyped-def]
    bus, sup, procs, log = start("fleet", seed=5)
    sup.wait_for_robots(1)
    transport = InProcessTransport(bus)
    sent = {}

    def forge(key: str, payload: bytes) -> None:  # replace robot 1's posts by a tampered copy
        if key.endswith("/list") and "done" not in sent:
            step, _ = decode_list(payload[4:], "t", 14)  # the whole list, for observers: signed for nobody
            frame = {
                "system": "t",
                "step": step + 1,
                "robot": 1,
                "nonce": procs[1].nonce,
                "width": 14,
                "candidates": [],
            }
            mutate(frame)
            sent["done"] = True  # signed with robot 1's own session key: these are a joined robot's mistakes
            cands = [Candidate(*c) for c in frame["candidates"]]  # type: ignore[attr-defined]
            body = encode_post(
                frame["system"], frame["step"], frame["robot"], frame["nonce"], frame["width"], cands, []
            )  # type: ignore[arg-type]
            transport.put(KEYS.robot(1, "post"), robot_frame(procs[1].key, KEYS.robot(1, "post"), body))

    transport.subscribe(KEYS.list, forge)
    records = list(sup.run(3))
    assert reason in log.getvalue()
    assert "01000000000000" not in records[1].messages  # robot 2's segment got nothing forged
    assert "00100000000111" not in records[1].messages  # nor robot 1's camera segment (a code the camera never posts)
    assert "00000100010000" not in records[1].messages  # nor the global segment (a NEED q0 for robot 4, forged)
    assert sup.refused_frames >= 1


def test_unknown_robot_ids_and_garbage_are_refused() -> None:
    bus, sup, _, log = start("fleet", seed=1)
    t = InProcessTransport(bus)
    t.put(KEYS.robot(9, "join"), encode({"robot": 9, "nonce": "x"}))
    t.put(KEYS.robot(1, "join"), b"\xff\xfe not json")
    sup.wait_for_robots(1)
    text = log.getvalue()
    assert "unknown robot id (the system has robots 1..4)" in text and "not a UTF-8 JSON frame" in text


def test_checkpoint_resume_gives_the_same_trace(tmp_path) -> None:  # type: ignore[no-untyped-def]
    ck = tmp_path / "ck.pickle"
    _, sup, _, _ = start("fleet", seed=6)
    sup.wait_for_robots(1)
    whole = lines(sup.run(50))
    _, first, _, _ = start("fleet", seed=6, checkpoint=ck)
    first.wait_for_robots(1)
    part1 = lines(first.run(20))
    _, second, _, _ = start("fleet", seed=99, resume=ck)  # the seed comes from the checkpoint
    second.wait_for_robots(1)
    part2 = lines(second.run(50))
    assert part1 + part2 == whole


# Written at the scenario's payload (6 bits: the camera's 3 feature bits padded with 0), so no padding
# changes the specificities: under ``bid`` chase (specificity 1.0) outbids align (0.6) although align
# is the stronger production, so ranking by strength instead of bidding would show.
BID_PROGRAM = """\
width 8
ignore: 00*0**** / 10001000 strength=4.5
halt:   00011*** / 10000000 strength=9.0 priority=1
flee:   00010*** / 10010000 strength=6.0
align:  0011**** / 10100000 strength=5.5
chase:  10100000 / 10011000 strength=5.0
"""


def policy_scenario(tmp_path, policy: str):  # type: ignore[no-untyped-def]
    """Two robots running a 5-production program under ``policy``; the camera posts at most one message
    per robot, so the third place on the list goes to the productions' candidates, by the policy."""
    (tmp_path / "p.prs").write_text(BID_PROGRAM)
    (tmp_path / "s.toml").write_text(
        f'[scenario]\nname = "{policy}"\n[world]\ngrid = [2, 2]\nrats = 12\nmax_camera_messages = 1\n'
        f'[system]\npolicy = "{policy}"\ncapacity = 3\n[[robot]]\nname = "bot"\nprogram = "p.prs"\ncount = 2\n'
    )
    return load_scenario(tmp_path / "s.toml")


@pytest.mark.parametrize("policy", ["priority", "strength", "random", "bid"])
def test_distributed_run_equals_in_process_under_every_policy(tmp_path, policy: str) -> None:  # type: ignore[no-untyped-def]
    scenario = policy_scenario(tmp_path, policy)
    bus, log = InProcessBus(), io.StringIO()
    sup = Supervisor(scenario, InProcessTransport(bus), KEYS, seed=3, log=log, step_timeout=2.0)
    for k in (1, 2):
        RobotProcessor(InProcessTransport(bus), KEYS, k, log=io.StringIO()).begin()
    sup.wait_for_robots(1)
    distributed = lines(sup.run(150))
    sim = Simulation(scenario, seed=3)
    in_process = lines(sim.run(150))
    internal_dropped = [
        m for line in in_process for m in json.loads(line)["dropped"] if m not in json.loads(line)["external"]
    ]
    assert len(internal_dropped) > 20  # the policy really decides between the productions' candidates
    assert distributed == in_process
    assert sup.sim.metrics_json() == sim.metrics_json()


def test_a_distributed_record_names_the_satisfied_productions_of_the_whole_set(tmp_path) -> None:  # type: ignore[no-untyped-def]
    scenario = policy_scenario(tmp_path, "priority")
    bus = InProcessBus()
    sup = Supervisor(scenario, InProcessTransport(bus), KEYS, seed=3, log=io.StringIO(), step_timeout=2.0)
    for k in (1, 2):
        RobotProcessor(InProcessTransport(bus), KEYS, k, log=io.StringIO()).begin()
    sup.wait_for_robots(1)
    sim = Simulation(scenario, seed=3)
    owners = set()
    for got, want in zip(sup.run(60), sim.run(60), strict=True):
        assert got.satisfied == want.satisfied
        owners |= {sup.sim.mrc.robot_of(i)[0] for i in got.satisfied}
    assert owners == {1, 2}  # both robots' productions fired, and are named by their robot (1…r) in the whole set


def test_every_absence_is_recorded_in_the_trace_with_its_reason() -> None:
    trace = io.StringIO()
    bus, sup, procs, _ = start("fleet-nolock", seed=3, trace=trace)
    sup.wait_for_robots(1)
    run = sup.run(30)
    for _ in range(11):
        next(run)
    bus._subs = [
        (e, h) for e, h in bus._subs if getattr(h, "__self__", None) not in (procs[3], procs[3].worker)
    ]  # 3 stops answering (list 10 went out, and was answered, as soon as it was made)
    list(run)
    got = [json.loads(x) for x in trace.getvalue().splitlines()]
    sim = Simulation(load_scenario("fleet-nolock"), seed=3)
    want = [sim.trace_line(r) for r in sim.run(30)]
    assert len(got) == 31 and got[:12] == want[:12]  # before the absence: the in-process run, byte for byte
    assert all("absent" not in line for line in got[:12])
    for line in got[12:]:  # from then on every step says who was absent and why
        assert line["absent"] == [{"robot": 3, "reason": "stalled: no post for step 12 within 0.05 s"}]
    assert sup.absent_log == [(11, 3, "stalled: no post for step 12 within 0.05 s")]

"""Issue 21, item 4: a step with every robot absent, and the end of a run, with real processes on
loopback (Zenoh multicast scouting off, explicit tcp/127.0.0.1 endpoints).

Every robot absent in one step (a replayed absence, the only worker stopped, the only robot
killed) is a step of the outside world's list, and the run goes on to its end. A run's end ends
every process of it: the workers see the end (sent until their liveliness tokens are gone) and
exit 0, the supervisor exits after its result, and a worker's threads do not grow with the
robots it hosts.
"""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from conftest import ROOT

pytest.importorskip("zenoh")

from mrcps.runtime.protocol import Keys, decode, encode
from mrcps.runtime.session import ROBOT_TAG, supervisor_frame
from mrcps.runtime.transport import InProcessBus, InProcessTransport
from tests.runtime.test_zenoh import MRCPS, free_port, spawn, wait_lines

pytestmark = pytest.mark.network


def finish(sup: subprocess.Popen[bytes], robots: list[subprocess.Popen[bytes]], timeout: float = 60) -> bytes:
    """The supervisor's stdout once it and the robots have exited (all killed if one overstays)."""
    try:
        out, _ = sup.communicate(timeout=timeout)
        for proc in robots:
            proc.wait(timeout=30)
        return out
    finally:
        for proc in [sup, *robots]:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()


def result(out: bytes) -> dict:  # type: ignore[type-arg]
    return json.loads(out.decode().splitlines()[-1])  # type: ignore[no-any-return]


def test_every_robot_absent_by_a_replayed_absence_is_a_step_not_a_crash(tmp_path: Path) -> None:
    """The issue's deterministic repro: clyde's only robot replayed absent at step 5."""
    absences = tmp_path / "a.jsonl"
    absences.write_text('{"step": 5, "absent": [{"robot": 1, "reason": "x"}]}\n')
    ep = f"tcp/127.0.0.1:{free_port()}"
    sup = spawn("supervisor", "clyde", "--listen", ep, "--system", "s1", "--steps", "20", "--json",
                "--replay-absences", str(absences), log=tmp_path / "sup.err")  # fmt: skip
    robot = spawn("robot", "--id", "1", "--connect", ep, "--system", "s1", log=tmp_path / "r.err")
    out = finish(sup, [robot])
    err = (tmp_path / "sup.err").read_text()
    assert sup.returncode == 0 and "Traceback" not in err, err[-2000:]
    assert result(out)["steps"] == 20 and result(out)["metrics"]["absent"] == [{"step": 4, "robot": 1, "reason": "x"}]
    assert "robot 1 (clyde-bot) absent at step 5 (replayed): x" in err
    assert robot.wait(timeout=30) == 0


def test_the_only_worker_stopped_for_3_s_is_absent_and_the_run_ends(tmp_path: Path) -> None:
    """SIGSTOP of the only worker: it stalls, every robot is absent, the run goes on to its end,
    and the stopped worker, continued, still sees the end (sent until its token is gone)."""
    ep, trace = f"tcp/127.0.0.1:{free_port()}", tmp_path / "t.jsonl"
    sup = spawn("supervisor", "clyde", "--listen", ep, "--system", "stop", "--steps", "200", "--json",
                "--step-timeout", "0.5", "--trace", str(trace), log=tmp_path / "sup.err")  # fmt: skip
    robot = spawn("robot", "--id", "1", "--connect", ep, "--system", "stop", log=tmp_path / "r.err")
    try:
        wait_lines(trace, 10)
        os.kill(robot.pid, signal.SIGSTOP)
        time.sleep(3)
    finally:
        os.kill(robot.pid, signal.SIGCONT)
    out = finish(sup, [robot])
    err = (tmp_path / "sup.err").read_text()
    assert sup.returncode == 0 and "Traceback" not in err, err[-2000:]
    absent = result(out)["metrics"]["absent"]
    assert result(out)["steps"] == 200 and absent and {a["robot"] for a in absent} == {1}
    assert absent[0]["reason"].startswith("stalled: no post for step")
    assert robot.wait(timeout=30) == 0
    assert "Traceback" not in (tmp_path / "r.err").read_text()


def test_killing_clydes_only_robot_is_an_absence_not_a_crash(tmp_path: Path) -> None:
    ep, trace = f"tcp/127.0.0.1:{free_port()}", tmp_path / "t.jsonl"
    sup = spawn("supervisor", "clyde", "--listen", ep, "--system", "killed", "--steps", "100", "--json",
                "--step-timeout", "0.5", "--trace", str(trace), log=tmp_path / "sup.err")  # fmt: skip
    robot = spawn("robot", "--id", "1", "--connect", ep, "--system", "killed", log=tmp_path / "r.err")
    wait_lines(trace, 10)
    robot.kill()
    out = finish(sup, [robot])
    err = (tmp_path / "sup.err").read_text()
    assert sup.returncode == 0 and "Traceback" not in err, err[-2000:]
    absent = result(out)["metrics"]["absent"]
    assert result(out)["steps"] == 100 and absent and {a["robot"] for a in absent} == {1}
    assert len(trace.read_text().splitlines()) == 102  # the header and steps 0..100


def test_a_second_process_refused_unsigned_leaves_the_run_alone(tmp_path: Path) -> None:
    """Without --key the supervisor answers a second process claiming a live robot with a refusal
    (which an unpinned robot reads unsigned): the second process exits with the reason, and the
    run goes on at its pace, its one robot never absent."""
    ep, trace = f"tcp/127.0.0.1:{free_port()}", tmp_path / "t.jsonl"
    sup = spawn("supervisor", "clyde", "--listen", ep, "--system", "twice", "--steps", "1000000",
                "--step-timeout", "2", "--trace", str(trace), log=tmp_path / "sup.err")  # fmt: skip
    robot = spawn("robot", "--id", "1", "--connect", ep, "--system", "twice", log=tmp_path / "r.err")
    second = None
    try:
        wait_lines(trace, 10)
        second = spawn("robot", "--id", "1", "--connect", ep, "--system", "twice", "--join-timeout", "20",
                       log=tmp_path / "r2.err")  # fmt: skip
        assert second.wait(timeout=40) == 2
        at = trace.read_text().count("\n")
        wait_lines(trace, at + 20, timeout=20)  # the steps go on
        assert sup.poll() is None and robot.poll() is None
    finally:
        for proc in [sup, robot, *([second] if second else [])]:
            if proc.poll() is None:
                proc.kill()
            proc.communicate()
    assert "robot 1 is already live" in (tmp_path / "r2.err").read_text().splitlines()[-1]
    assert "refused a second process claiming robot 1" in (tmp_path / "sup.err").read_text()
    assert not any('"absent"' in line for line in trace.read_text().splitlines()[1:-1])


def test_a_forged_unsigned_refusal_does_not_stop_a_rejoin() -> None:
    """An unpinned robot rejoining reads unsigned refusals (anyone can forge one): a refusal is
    not final then; it goes on joining and joins the next supervisor (it once stopped trying and
    sat, between sessions, forever)."""
    from mrcps.runtime.processor import RobotProcessor
    from mrcps.runtime.supervisor import Supervisor
    from mrcps.sim.scenario import load_scenario

    keys, bus = Keys("forge"), InProcessBus()
    first = Supervisor(load_scenario("clyde"), InProcessTransport(bus), keys, log=io.StringIO(), step_timeout=0.2)
    proc = RobotProcessor(InProcessTransport(bus), keys, 1, log=io.StringIO())
    proc.END_GRACE, proc.rejoin_timeout = 0.05, 20.0  # type: ignore[misc]
    proc.begin()
    first.wait_for_robots(5)
    attacker = InProcessTransport(bus)

    def refuse(key: str, payload: bytes) -> None:  # every join answered with an unsigned refusal
        nonce = decode(payload[ROBOT_TAG:]).get("nonce")
        where = keys.robot(1, "welcome")
        attacker.put(where, supervisor_frame({}, where, encode({"robot": 1, "nonce": nonce, "accepted": False,
                                                               "reason": "forged"})))  # fmt: skip

    attacker.subscribe(keys.robot(1, "join"), refuse)
    run = first.run(50)
    for _ in range(5):
        next(run)
    first.close()  # the supervisor dies mid-run: the robot joins again, and is refused (forged)
    deadline = time.monotonic() + 10
    while "a join was refused (forged)" not in proc.log.getvalue():  # type: ignore[attr-defined]
        assert time.monotonic() < deadline, proc.log.getvalue()  # type: ignore[attr-defined]
        time.sleep(0.05)
    second = Supervisor(load_scenario("clyde"), InProcessTransport(bus), keys, log=io.StringIO(), step_timeout=0.2)
    second.wait_for_robots(10)
    assert len(list(second.run(5))) == 6 and not proc.lost.is_set() and proc.ended.is_set()


def test_a_runs_end_ends_every_process_of_it(tmp_path: Path) -> None:
    """A supervisor and three worker processes (robots 1-2, 3, 4): after the result every worker
    exits 0 within seconds, with no traceback, and so does the supervisor."""
    ep, trace = f"tcp/127.0.0.1:{free_port()}", tmp_path / "t.jsonl"
    sup = spawn("supervisor", "fleet", "--listen", ep, "--system", "end", "--steps", "30", "--json",
                "--step-timeout", "5", "--trace", str(trace), log=tmp_path / "sup.err")  # fmt: skip
    workers = [
        spawn("robot", "--id", ids, "--connect", ep, "--system", "end", log=tmp_path / f"w{i}.err")
        for i, ids in enumerate(("1-2", "3", "4"))
    ]
    try:
        wait_lines(trace, 32, timeout=90)  # the header and steps 0..30: the last step is out
        done = time.monotonic()
        codes = [w.wait(timeout=15) for w in workers]
        out, _ = sup.communicate(timeout=15)
        ended = time.monotonic() - done
    finally:
        for proc in [sup, *workers]:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    assert sup.returncode == 0 and result(out)["steps"] == 30, (tmp_path / "sup.err").read_text()[-2000:]
    assert codes == [0, 0, 0] and ended < 12
    for i in range(3):
        err = (tmp_path / f"w{i}.err").read_text()
        assert "run ended after" in err and "Traceback" not in err and "joining again" not in err, err[-2000:]


def threads_while_joining(ids: str, tmp_path: Path) -> int:
    """The threads of ``mrcps robot --id IDS`` once all its robots have sent their joins (to an
    endpoint nobody answers on)."""
    with (tmp_path / f"{ids}.err").open("wb") as log:  # the child keeps its own copy of the descriptor
        proc = subprocess.Popen(
            [*MRCPS, "robot", "--id", ids, "--connect", f"tcp/127.0.0.1:{free_port()}", "--system", "quiet",
             "--join-timeout", "60"],
            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=log,
        )  # fmt: skip
    try:
        time.sleep(6)  # past the imports, the session and every robot's begin (its subscriptions)
        counts = []
        for _ in range(5):
            counts.append(len(os.listdir(f"/proc/{proc.pid}/task")))
            time.sleep(0.2)
        return max(counts)
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=30)


def test_a_workers_threads_do_not_grow_with_the_robots_it_hosts(tmp_path: Path) -> None:
    """Each robot's own subscriptions (welcome, notice, end, liveliness) cost a Zenoh callback
    thread each: 1,024 robots in a worker were 4,100 threads. The worker subscribes once."""
    one, many = threads_while_joining("1", tmp_path), threads_while_joining("1-256", tmp_path)
    assert many <= one + 4, (one, many)

"""Real Zenoh sessions on loopback only (multicast scouting off, explicit tcp/127.0.0.1 endpoints)."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from conftest import ROOT

pytest.importorskip("zenoh")

from mrcps.sim.scenario import load_scenario
from mrcps.sim.simulation import Simulation

pytestmark = pytest.mark.network
MRCPS = [sys.executable, "-m", "mrcps.cli"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def spawn(*args: str, log: Path, cwd: Path = ROOT) -> subprocess.Popen[bytes]:
    with log.open("wb") as err:  # the child keeps its own copy of the descriptor
        out = subprocess.PIPE if args[0] == "supervisor" else subprocess.DEVNULL
        return subprocess.Popen([*MRCPS, *args], cwd=cwd, stdout=out, stderr=err)


def trace_lines(path: Path) -> list[str]:
    """A supervisor's trace without its header line (checked to be one: no ``step`` key)."""
    head, *lines = path.read_text().splitlines()
    assert "step" not in json.loads(head) and json.loads(head)["format"] == "mrcps-trace"
    return lines


def wait_lines(path: Path, n: int, timeout: float = 60) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and path.read_text().count("\n") >= n:
            return
        time.sleep(0.1)
    raise AssertionError(f"{path} did not reach {n} lines")


def test_distributed_run_over_zenoh_equals_in_process(tmp_path: Path) -> None:
    port = free_port()
    trace = tmp_path / "sup.jsonl"
    sup = spawn(
        "supervisor",
        "fleet",
        "--listen",
        f"tcp/127.0.0.1:{port}",
        "--steps",
        "60",
        "--step-timeout",
        "15",
        "--seed",
        "7",
        "--json",
        "--trace",
        str(trace),
        "--system",
        "eq",
        log=tmp_path / "sup.err",
    )
    robots = [
        spawn(
            "robot", "--id", str(k), "--connect", f"tcp/127.0.0.1:{port}", "--system", "eq", log=tmp_path / f"r{k}.err"
        )
        for k in range(1, 5)
    ]
    out, _ = sup.communicate(timeout=120)
    for r in robots:
        assert r.wait(timeout=30) == 0  # robot processors end cleanly with the run
    assert sup.returncode == 0, (tmp_path / "sup.err").read_text()
    result = json.loads(out.decode().splitlines()[-1])
    sim = Simulation(load_scenario("fleet"), seed=7)
    expected = [json.dumps(sim.trace_line(rec)) for rec in sim.run(60)]
    assert trace_lines(trace) == expected
    metrics = sim.metrics_json()
    assert {
        k: v for k, v in result["metrics"].items() if k not in ("absent", "refused_frames", "dropped_events")
    } == metrics
    assert result["metrics"]["absent"] == [] and result["metrics"]["refused_frames"] == 0


def test_bid_policy_over_zenoh_equals_in_process(tmp_path: Path) -> None:
    """The bid policy, where the robot processors once ranked while the in-process system bid."""
    from runtime.test_inprocess import policy_scenario

    scenario = policy_scenario(tmp_path, "bid")
    port = free_port()
    trace = tmp_path / "sup.jsonl"
    listen = ["--listen", f"tcp/127.0.0.1:{port}", "--system", "bid"]
    sup = spawn(
        "supervisor", str(scenario.path), *listen, "--steps", "120", "--step-timeout", "15", "--seed", "3",
        "--json", "--trace", str(trace), log=tmp_path / "sup.err",
    )  # fmt: skip
    robots = [
        spawn(
            "robot", "--id", str(k), "--connect", f"tcp/127.0.0.1:{port}", "--system", "bid", log=tmp_path / f"r{k}.err"
        )
        for k in (1, 2)
    ]
    out, _ = sup.communicate(timeout=120)
    for r in robots:
        assert r.wait(timeout=30) == 0
    assert sup.returncode == 0, (tmp_path / "sup.err").read_text()
    sim = Simulation(scenario, seed=3)
    expected = [json.dumps(sim.trace_line(rec)) for rec in sim.run(120)]
    assert trace_lines(trace) == expected
    assert json.loads(out.decode().splitlines()[-1])["metrics"]["refused_frames"] == 0


def test_killing_a_robot_processor_mid_run(tmp_path: Path) -> None:
    scenario = tmp_path / "three.toml"
    scenario.write_text(
        (ROOT / "examples" / "scenarios" / "fleet-nolock.toml")
        .read_text()
        .replace("count = 4", "count = 3")
        .replace('"../', f'"{ROOT / "examples"}/')
    )
    port = free_port()
    trace = tmp_path / "t.jsonl"
    sup = spawn(
        "supervisor",
        str(scenario),
        "--listen",
        f"tcp/127.0.0.1:{port}",
        "--steps",
        "120",
        "--step-timeout",
        "5",
        "--json",
        "--trace",
        str(trace),
        "--system",
        "kill",
        log=tmp_path / "sup.err",
    )
    robots = {
        k: spawn(
            "robot",
            "--id",
            str(k),
            "--connect",
            f"tcp/127.0.0.1:{port}",
            "--system",
            "kill",
            log=tmp_path / f"r{k}.err",
        )
        for k in (1, 2, 3)
    }
    wait_lines(trace, 30)
    os.kill(robots[2].pid, signal.SIGKILL)
    out, _ = sup.communicate(timeout=120)
    err = (tmp_path / "sup.err").read_text()
    assert sup.returncode == 0, err
    result = json.loads(out.decode().splitlines()[-1])
    records = [json.loads(x) for x in trace_lines(trace)]
    assert len(records) == 121  # the run finished
    absent = result["metrics"]["absent"]
    assert absent and {a["robot"] for a in absent} == {2}  # the killed robot's absence is recorded
    assert "robot 2 (bot2) marked absent" in err and "robot 1" not in err.split("joined")[-1]
    killed_at = absent[0]["step"]
    late = records[killed_at + 3 :]
    for r in late:  # the others go on posting every step; robot 2's productions no longer fire
        assert not any(lbl.startswith("bot2.") for lbl in r["fired"])
    for k in (1, 3):  # the survivors answered every list to the end and stopped cleanly
        assert robots[k].wait(timeout=30) == 0
        answered = int((tmp_path / f"r{k}.err").read_text().split("run ended after ")[1].split()[0])
        assert answered >= 120
    assert robots[2].wait(timeout=5) == -signal.SIGKILL


def test_authentication_and_access_control(tmp_path: Path) -> None:
    (tmp_path / "run").mkdir()  # the supervisor's working directory (it once wrote the passwords to its parent)
    users = tmp_path / "users.txt"
    users.write_text("".join(f"robot{k}:secret{k}\n" for k in range(1, 5)))
    for k in range(1, 5):
        (tmp_path / f"pw{k}").write_text(f"secret{k}\n")
    (tmp_path / "wrong").write_text("nope\n")
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    sup = spawn(
        "supervisor",
        "fleet",
        "--listen",
        ep,
        "--steps",
        "20",
        "--step-timeout",
        "15",
        "--json",
        "--system",
        "auth",
        "--users",
        str(users),
        "--join-timeout",
        "40",
        log=tmp_path / "sup.err",
        cwd=tmp_path / "run",
    )
    # robot 3's credentials cannot claim robot 2's keys (Zenoh access control drops the join)
    impostor = spawn(
        "robot",
        "--id",
        "2",
        "--connect",
        ep,
        "--system",
        "auth",
        "--user",
        "robot3",
        "--password-file",
        str(tmp_path / "pw3"),
        "--join-timeout",
        "3",
        log=tmp_path / "imp.err",
    )
    # a wrong password cannot even open a session with the supervisor
    stranger = spawn(
        "robot",
        "--id",
        "1",
        "--connect",
        ep,
        "--system",
        "auth",
        "--user",
        "robot1",
        "--password-file",
        str(tmp_path / "wrong"),
        "--join-timeout",
        "3",
        log=tmp_path / "str.err",
    )
    assert impostor.wait(timeout=30) == 2 and "no answer" in (tmp_path / "imp.err").read_text()
    stranger_err = (tmp_path / "str.err").read_text() if stranger.wait(timeout=30) == 2 else "did not exit with 2"
    assert "authentication failed" in stranger_err and "robot1" in stranger_err  # not "no answer"
    assert len(stranger_err.strip().splitlines()) == 1
    robots = [
        spawn(
            "robot",
            "--id",
            str(k),
            "--connect",
            ep,
            "--system",
            "auth",
            "--user",
            f"robot{k}",
            "--password-file",
            str(tmp_path / f"pw{k}"),
            log=tmp_path / f"r{k}.err",
        )
        for k in range(1, 5)
    ]
    out, _ = sup.communicate(timeout=120)
    assert sup.returncode == 0, (tmp_path / "sup.err").read_text()
    result = json.loads(out.decode().splitlines()[-1])
    assert result["steps"] == 20 and result["metrics"]["absent"] == []
    secrets = sorted(
        str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*") if p.is_file() and "secret" in p.read_text()
    )
    assert secrets == ["pw1", "pw2", "pw3", "pw4", "users.txt"]  # read in place, never copied
    assert sorted(p.name for p in tmp_path.iterdir() if "users" in p.name) == ["users.txt"]  # never copied
    for r in robots:
        assert r.wait(timeout=30) == 0


def test_a_busy_port_is_one_clear_line(tmp_path: Path) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        proc = subprocess.run(
            [*MRCPS, "supervisor", "fleet", "--listen", f"tcp/127.0.0.1:{port}", "--steps", "1"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "Address already in use" in proc.stderr and ".rs:" not in proc.stderr


def test_an_attacker_on_the_network_cannot_forge_take_over_or_kill(tmp_path: Path) -> None:
    """Issue 12's probes, from a plain Zenoh peer on loopback during a run: frames that once killed
    the supervisor, posts and joins under an alias id, forged and aliased liveliness withdrawals,
    posts with the public nonce, a takeover join, forged lists and a 1-byte end."""
    from mrcps.runtime.protocol import Keys, encode
    from mrcps.runtime.session import KeyPair, robot_frame, supervisor_frame
    from mrcps.runtime.zenoh_transport import ZenohTransport

    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    trace = tmp_path / "sup.jsonl"
    sup = spawn(
        "supervisor", "fleet", "--listen", ep, "--steps", "300", "--step-timeout", "15", "--seed", "7",
        "--json", "--trace", str(trace), "--system", "atk", log=tmp_path / "sup.err",
    )  # fmt: skip
    keys = Keys("atk")
    tokens: dict[int, str] = {}
    steps = {"last": 0}
    seen_supervisor = threading.Event()

    def on_token(key: str, alive: bool) -> None:
        parts = key.split("/")
        if alive and parts[3].isdigit():
            tokens[int(parts[3])] = parts[4]  # the public session ids

    def on_list(key: str, payload: bytes) -> None:
        count = int.from_bytes(payload[:4], "big")
        steps["last"] = int.from_bytes(payload[4 + 20 * count + 12 : 4 + 20 * count + 20], "little")  # header step

    robots: list[subprocess.Popen[bytes]] = []
    attacker = None
    try:
        deadline = time.monotonic() + 30
        while attacker is None and time.monotonic() < deadline:
            try:  # the supervisor's endpoint may not be listening yet
                attacker = ZenohTransport([f"tcp/127.0.0.1:{free_port()}"], [ep])
            except Exception:
                time.sleep(0.2)
        assert attacker is not None
        attacker.watch_liveliness(keys.key("supervisor", "*"), lambda k, a: seen_supervisor.set() if a else None)
        attacker.watch_liveliness(keys.key("alive", "**"), on_token)
        attacker.subscribe(keys.list, on_list)
        assert seen_supervisor.wait(30)  # connected before the robots join: it sees the whole run
        robots = [
            spawn("robot", "--id", str(k), "--connect", ep, "--system", "atk", log=tmp_path / f"r{k}.err")
            for k in range(1, 5)
        ]
        attacked = 0
        while sup.poll() is None and attacked < 400:
            time.sleep(0.005)
            if len(tokens) < 4 or steps["last"] == 0:
                continue
            attacked += 1
            step = steps["last"] + 1
            body = {
                "step": step,
                "robot": 2,
                "nonce": tokens[2],
                "fired": [],
                "candidates": [["0" * 13 + "1", 0, 1.0, 1 << 32]],
            }
            attacker.put(keys.robot(1, "post"), b"1" * 5000)
            attacker.put(keys.robot(1, "join"), b"[" * 100000)
            attacker.put(keys.robot(2, "post"), b"\0" * 32 + encode(body))
            attacker.put(keys.robot(2, "post"), robot_frame(os.urandom(32), keys.robot(2, "post"), encode(body)))
            attacker.put(keys.robot("02", "post"), b"\0" * 32 + encode(body))
            join = {"robot": 2, "nonce": "evil", "dh": KeyPair().public_hex}
            attacker.put(keys.robot(2, "join"), b"\0" * 32 + encode(join))
            attacker.put(keys.robot("02", "join"), b"\0" * 32 + encode(join))
            attacker.put(keys.end, b"x")
            attacker.put(keys.list, supervisor_frame({2: b"g"}, keys.list, encode({"step": step, "messages": []})))
            if attacked % 50 == 1:
                for alias in ("2", "02"):
                    attacker.declare_token(keys.alive(alias, tokens[2])).undeclare()
        out, _ = sup.communicate(timeout=120)
        codes = [r.wait(timeout=30) for r in robots]  # the robots end cleanly with the run
    finally:
        if attacker is not None:
            attacker.close()
        for proc in [sup, *robots]:
            if proc.poll() is None:
                proc.kill()
            proc.communicate()
    err = (tmp_path / "sup.err").read_text()
    assert sup.returncode == 0, err
    assert attacked > 20 and "Traceback" not in err
    assert codes == [0, 0, 0, 0]
    result = json.loads(out.decode().splitlines()[-1])
    sim = Simulation(load_scenario("fleet"), seed=7)
    assert trace_lines(trace) == [json.dumps(sim.trace_line(rec)) for rec in sim.run(300)]
    assert result["metrics"]["absent"] == [] and result["metrics"]["refused_frames"] > 0
    assert "refused a second process claiming robot 2" in err and "bad tag" in err


def test_robots_rejoin_a_resumed_supervisor_after_it_is_killed(tmp_path: Path) -> None:
    """SIGKILL the supervisor mid-run; a supervisor resumed from its checkpoint on the same
    endpoint gets the same robot processors back, and the two traces join into the run's."""
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    ck, t1, t2 = tmp_path / "ck.json", tmp_path / "t1.jsonl", tmp_path / "t2.jsonl"
    common = ["--listen", ep, "--steps", "200", "--step-timeout", "1", "--system", "rs", "--checkpoint", str(ck)]
    first = spawn("supervisor", "fleet", *common, "--seed", "7", "--trace", str(t1), log=tmp_path / "s1.err")
    robots = [
        spawn("robot", "--id", str(k), "--connect", ep, "--system", "rs", "--rejoin-timeout", "60",
              log=tmp_path / f"r{k}.err")
        for k in range(1, 5)
    ]  # fmt: skip
    second = None
    try:
        wait_lines(t1, 40)
        first.send_signal(signal.SIGKILL)
        first.communicate(timeout=30)
        step = json.loads(ck.read_text())["body"]["step"]
        written = trace_lines(t1)
        assert len(written) >= step + 1  # every line up to the checkpoint was on disk
        second = spawn("supervisor", "fleet", *common, "--resume", str(ck), "--trace", str(t2), "--json",
                       log=tmp_path / "s2.err")  # fmt: skip
        out, _ = second.communicate(timeout=120)
        codes = [r.wait(timeout=30) for r in robots]
    finally:
        for proc in [first, *robots, *([second] if second else [])]:
            if proc.poll() is None:
                proc.kill()
            proc.communicate()
    assert second.returncode == 0, (tmp_path / "s2.err").read_text()
    assert codes == [0, 0, 0, 0]
    assert all("the supervisor is gone; joining again" in (tmp_path / f"r{k}.err").read_text() for k in range(1, 5))
    sim = Simulation(load_scenario("fleet"), seed=7)
    expected = [json.dumps(sim.trace_line(rec)) for rec in sim.run(200)]
    assert written[: step + 1] + t2.read_text().splitlines() == expected
    assert json.loads(out.decode().splitlines()[-1])["metrics"]["absent"] == []


def test_a_robot_exits_cleanly_when_its_supervisor_dies_for_good(tmp_path: Path) -> None:
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    trace = tmp_path / "t.jsonl"
    sup = spawn("supervisor", "clyde", "--listen", ep, "--steps", "100000", "--step-timeout", "0.5",
                "--system", "die", "--trace", str(trace), log=tmp_path / "s.err")  # fmt: skip
    robot = spawn("robot", "--id", "1", "--connect", ep, "--system", "die", "--rejoin-timeout", "1",
                  log=tmp_path / "r.err")  # fmt: skip
    try:
        wait_lines(trace, 20)
        sup.send_signal(signal.SIGKILL)
        sup.communicate(timeout=30)
        assert robot.wait(timeout=60) == 2
    finally:
        for proc in (sup, robot):
            if proc.poll() is None:
                proc.kill()
            proc.communicate()
    err = (tmp_path / "r.err").read_text()
    assert "the supervisor is gone; joining again" in err and "Traceback" not in err
    assert err.splitlines()[-1] == "mrcps: error: robot 1: the supervisor is gone and none answered within 1 s"


def test_many_robots_in_one_process_over_one_session_equal_in_process(tmp_path: Path) -> None:
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    trace = tmp_path / "t.jsonl"
    sup = spawn("supervisor", "fleet", "--listen", ep, "--steps", "60", "--step-timeout", "15", "--seed", "5",
                "--json", "--trace", str(trace), "--system", "many", log=tmp_path / "sup.err")  # fmt: skip
    workers = [
        spawn("robot", "--id", ids, "--connect", ep, "--system", "many", log=tmp_path / f"w{i}.err")
        for i, ids in enumerate(("1-2", "3,4"))
    ]
    sup.communicate(timeout=120)
    assert [w.wait(timeout=30) for w in workers] == [0, 0]
    assert sup.returncode == 0, (tmp_path / "sup.err").read_text()
    sim = Simulation(load_scenario("fleet"), seed=5)
    assert trace_lines(trace) == [json.dumps(sim.trace_line(rec)) for rec in sim.run(60)]
    assert "robot 3: run ended after 60 steps" in (tmp_path / "w1.err").read_text()


@pytest.mark.parametrize("ids", ["0", "02", "3-1", "1,1", "x", "1-5000"])
def test_bad_robot_id_lists_are_one_clear_line(ids: str) -> None:
    proc = subprocess.run(
        [*MRCPS, "robot", "--id", ids, "--connect", "tcp/127.0.0.1:9"],
        cwd=ROOT, capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert proc.returncode == 2 and proc.stdout == "" and "--id" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.slow
def test_a_robot_stalled_past_the_lease_is_told_why_and_rejoins(tmp_path: Path) -> None:
    """SIGSTOP a robot processor past Zenoh's lease (10 s): its session ends; when it wakes up its
    posts are refused with a signed notice saying why, and it joins again."""
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    trace = tmp_path / "t.jsonl"
    sup = spawn("supervisor", "fleet-nolock", "--listen", ep, "--steps", "1000000", "--step-timeout", "0.5",
                "--system", "stall", "--trace", str(trace), log=tmp_path / "sup.err")  # fmt: skip
    robots = {
        k: spawn("robot", "--id", str(k), "--connect", ep, "--system", "stall", log=tmp_path / f"r{k}.err")
        for k in (1, 2)
    }
    for k in (3, 4):
        robots[k] = spawn("robot", "--id", str(k), "--connect", ep, "--system", "stall", log=tmp_path / f"r{k}.err")
    err = tmp_path / "sup.err"
    try:
        wait_lines(trace, 20)
        os.kill(robots[2].pid, signal.SIGSTOP)
        deadline = time.monotonic() + 40
        while "liveliness lost" not in err.read_text():
            assert time.monotonic() < deadline, err.read_text()[-2000:]
            time.sleep(0.2)
        os.kill(robots[2].pid, signal.SIGCONT)
        while err.read_text().count("robot 2 (bot2) joined") < 2:
            assert time.monotonic() < deadline + 30, err.read_text()[-2000:]
            time.sleep(0.2)
        text = err.read_text()
        assert "refused a post from robot 2's ended session: marked absent at step" in text
        assert "told it to join again" in text
        r2 = (tmp_path / "r2.err").read_text()
        assert "the supervisor ended its session (marked absent at step" in r2 and "joining again" in r2
    finally:
        for proc in [sup, *robots.values()]:
            if proc.poll() is None:
                proc.kill()
            proc.communicate()


def test_robots_pinned_with_supervisor_key_join_only_that_supervisor(tmp_path: Path) -> None:
    """An impostor supervisor (same system, its own key) answers a pinned robot's joins in vain."""
    eps = [f"tcp/127.0.0.1:{free_port()}" for _ in range(2)]
    common = ["clyde", "--steps", "30", "--step-timeout", "15", "--json", "--system", "pin"]
    sup = spawn("supervisor", *common, "--listen", eps[0], "--key", str(tmp_path / "sup.key"),
                log=tmp_path / "sup.err")  # fmt: skip
    impostor = spawn("supervisor", *common, "--listen", eps[1], "--key", str(tmp_path / "imp.key"),
                     "--join-timeout", "60", log=tmp_path / "imp.err")  # fmt: skip
    robots = []
    try:
        deadline = time.monotonic() + 30
        while not (tmp_path / "sup.key.pub").exists():
            assert time.monotonic() < deadline
            time.sleep(0.1)
        assert (tmp_path / "sup.key").stat().st_mode & 0o777 == 0o600
        pinned = ["--system", "pin", "--supervisor-key", str(tmp_path / "sup.key.pub")]
        robots.append(spawn("robot", "--id", "1", "--connect", eps[1], *pinned, "--join-timeout", "3",
                            log=tmp_path / "w.err"))  # fmt: skip
        assert robots[0].wait(timeout=30) == 2 and "no answer" in (tmp_path / "w.err").read_text()
        robots.append(spawn("robot", "--id", "1", "--connect", eps[0], *pinned, log=tmp_path / "r.err"))
        out, _ = sup.communicate(timeout=120)
        code = robots[1].wait(timeout=30)
    finally:
        for proc in [sup, impostor, *robots]:
            if proc.poll() is None:
                proc.kill()
            proc.communicate()
    assert sup.returncode == 0 and code == 0, (tmp_path / "sup.err").read_text()
    assert json.loads(out.decode().splitlines()[-1])["steps"] == 30


@pytest.mark.slow
def test_256_robots_over_4_worker_processes_equal_the_in_process_run(tmp_path: Path) -> None:
    """Issue 12 item 4: 256 robot processors, 64 per worker process (one Zenoh session each)."""
    from mrcps.sim.scale import scale_scenario_text

    scenario = tmp_path / "scale-256.toml"
    scenario.write_text(scale_scenario_text(256, steps=12))
    port, trace = free_port(), tmp_path / "sup.jsonl"
    sup = spawn(
        "supervisor", str(scenario), "--listen", f"tcp/127.0.0.1:{port}", "--steps", "12",
        "--step-timeout", "60", "--join-timeout", "120", "--json", "--trace", str(trace), "--system", "big",
        log=tmp_path / "sup.err",
    )  # fmt: skip
    workers = [
        spawn(
            "robot",
            "--id",
            f"{64 * w + 1}-{64 * (w + 1)}",
            "--connect",
            f"tcp/127.0.0.1:{port}",
            "--system",
            "big",
            log=tmp_path / f"w{w}.err",
        )
        for w in range(4)
    ]
    out, _ = sup.communicate(timeout=600)
    for w in workers:
        assert w.wait(timeout=60) == 0
    assert sup.returncode == 0, (tmp_path / "sup.err").read_text()[-2000:]
    sim = Simulation(load_scenario(scenario), seed=0)
    expected = [json.dumps(sim.trace_line(rec)) for rec in sim.run(12)]
    assert trace_lines(trace) == expected
    assert json.loads(out.decode().splitlines()[-1])["metrics"]["absent"] == []


def test_wanted_follows_subscribers_as_they_come_and_go() -> None:
    """``wanted`` (whether to send channel-2 commands at all) follows Zenoh's matching status
    through a listener: false with nobody subscribed, true once a peer subscribes, false again
    once it undeclares."""
    from mrcps.runtime.zenoh_transport import ZenohTransport

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    a = ZenohTransport([endpoint])
    b = ZenohTransport(["tcp/127.0.0.1:0"], [endpoint])
    try:

        def until(value: bool) -> bool:
            deadline = time.monotonic() + 10
            while a.wanted("mrcps/w/cmd/1") != value and time.monotonic() < deadline:
                time.sleep(0.02)
            return a.wanted("mrcps/w/cmd/1") == value

        assert until(False)
        sub = b.subscribe("mrcps/w/cmd/*", lambda k, p: None)
        assert until(True)
        sub.undeclare()
        assert until(False)
    finally:
        b.close()
        a.close()

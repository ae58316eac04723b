"""``--users``: every user gets exactly the keys the docs grant it (issue 21). Real Zenoh sessions on
loopback with user/password authentication (multicast scouting off, explicit tcp/127.0.0.1 endpoints)."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from conftest import ROOT

pytest.importorskip("zenoh")

from mrcps.runtime.protocol import Keys
from mrcps.runtime.zenoh_transport import ZenohAuth, ZenohTransport
from tests.runtime.test_zenoh import free_port, spawn

pytestmark = pytest.mark.network
MRCPS = [sys.executable, "-m", "mrcps.cli"]


def _connect(ep: str, user: str, password: str) -> ZenohTransport:
    deadline = time.monotonic() + 20
    while True:
        t = ZenohTransport([f"tcp/127.0.0.1:{free_port()}"], [ep], ZenohAuth(user=user, password=password))
        while not t.peers() and time.monotonic() < deadline:
            time.sleep(0.05)
        if t.peers():
            return t
        t.close()
        if time.monotonic() > deadline:
            raise AssertionError(f"{user} could not connect to {ep}")


def test_each_user_publishes_only_its_own_robot_keys_and_observers_nothing(tmp_path: Path) -> None:
    """The supervisor side's access control, as the CLI builds it (user robot<k>: robot k's keys;
    anyone else: read-only), against real sessions: what reaches the supervisor's session is exactly
    what each user was granted. Robot 5 has no user: nobody may publish its keys."""
    keys = Keys("acl")
    users = {"robot1": "p1", "robot2": "p2", "observer": "po"}
    path = tmp_path / "users.txt"
    path.write_text("".join(f"{u}:{p}\n" for u, p in users.items()))
    acl = {"robot1": keys.published_by(1), "robot2": keys.published_by(2), "observer": []}
    ep = f"tcp/127.0.0.1:{free_port()}"
    sup = ZenohTransport([ep], (), ZenohAuth(dictionary=users, dictionary_file=path, acl=acl))
    got: set[tuple[str, str]] = set()
    tokens: set[str] = set()
    lock = threading.Lock()

    def on_frame(key: str, payload: bytes) -> None:
        with lock:
            got.add((key.split("/", 2)[2], payload.decode()))

    def on_token(key: str, alive: bool) -> None:
        if alive:
            with lock:
                tokens.add(key.split("/", 2)[2])

    sup.subscribe("mrcps/**", on_frame)
    sup.subscribe("other/**", on_frame)
    sup.watch_liveliness("mrcps/**", on_token)
    sessions = {u: _connect(ep, u, p) for u, p in users.items()}
    lists: list[str] = []
    sessions["observer"].subscribe(keys.list, lambda k, p: lists.append(p.decode()))
    try:
        time.sleep(0.5)  # the subscriptions are known on both sides
        wanted = [
            "robot/1/join", "robot/1/post", "worker/1/post", "robot/2/join", "robot/3/join", "robot/5/join",
            "robot/01/join", "worker/2/post", "worker/5/post", "list", "end", "route/1", "cmd/1",
            "robot/1/welcome", "supervisor/x",
        ]  # fmt: skip
        granted = {
            ("robot/1/join", "robot1"),
            ("robot/1/post", "robot1"),
            ("worker/1/post", "robot1"),
            ("robot/2/join", "robot2"),
            ("worker/2/post", "robot2"),
            ("list", "the list"),  # the supervisor's own
        }
        for user, t in sessions.items():
            for alias in ("1", "2", "3", "5", "01"):
                t.declare_token(keys.alive(alias, user))
            t.declare_token(keys.key("supervisor", user))
        # every put is sent again until what is granted has all arrived (on a loaded machine a first
        # put can beat the subscription's propagation): a denied put never arrives however often sent
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            for user, t in sessions.items():
                for key in wanted:
                    t.put(keys.key(key), user.encode())
                t.put("other/key", user.encode())
            sup.put(keys.list, b"the list")
            time.sleep(0.1)
            with lock:
                done = granted <= got and {"alive/1/robot1", "alive/2/robot2"} <= tokens
            if done and lists:
                break
        time.sleep(1.0)  # anything denied had as long to arrive as what was granted
        with lock:
            frames, live = set(got), set(tokens)
    finally:
        for t in sessions.values():
            t.close()
        sup.close()
    assert frames == granted
    assert live == {"alive/1/robot1", "alive/2/robot2"}
    assert "the list" in lists  # the observer reads


def _users_file(tmp_path: Path, lines: list[str]) -> Path:
    path = tmp_path / "users.txt"
    path.write_text("".join(f"{line}\n" for line in lines))
    return path


@pytest.mark.parametrize(
    ("line", "says"),
    [
        ("robot01:pw", "write robot1"),
        ("robot0:pw", "robots are numbered from 1"),
        ("robot0000000000007:pw", "write robot7"),
        ("robot1234567890:pw", "at most 9 digits"),
    ],
)
def test_a_non_canonical_robot_user_is_one_clear_line_naming_file_and_line(
    tmp_path: Path, line: str, says: str
) -> None:
    users = _users_file(tmp_path, ["robot1:a", "robot2:b", line, "robot3:c", "robot4:d"])
    proc = subprocess.run(
        [*MRCPS, "supervisor", "fleet", "--listen", f"tcp/127.0.0.1:{free_port()}", "--users", str(users)],
        cwd=ROOT, capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1, proc.stderr
    assert f"{users}:3:" in proc.stderr and says in proc.stderr and "observer" in proc.stderr


def test_a_run_whose_robots_lack_users_is_refused_before_it_starts(tmp_path: Path) -> None:
    users = _users_file(tmp_path, ["robot1:a", "observer:o", "robot3:c"])
    proc = subprocess.run(
        [*MRCPS, "supervisor", "fleet", "--listen", f"tcp/127.0.0.1:{free_port()}", "--users", str(users)],
        cwd=ROOT, capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "robot2, robot4" in proc.stderr and "2 of the 4 robots" in proc.stderr


def test_an_observer_started_first_cannot_take_a_robots_slot(tmp_path: Path) -> None:
    """Issue 21: ``mrcps robot --id 3 --user observer`` started first took robot 3's slot and the
    real robot3 was refused as "already live". Now the observer's join never reaches the
    supervisor; robot3 joins and the run ends cleanly."""
    names = ["robot1", "robot2", "robot3", "robot4", "observer", "robot9"]
    users = _users_file(tmp_path, [f"{u}:pw-{u}" for u in names])
    for u in names:
        (tmp_path / u).write_text(f"pw-{u}\n")
    ep = f"tcp/127.0.0.1:{free_port()}"
    sup = spawn(
        "supervisor", "fleet", "--listen", ep, "--steps", "15", "--step-timeout", "15", "--json",
        "--system", "obs", "--users", str(users), "--join-timeout", "60", log=tmp_path / "sup.err",
    )  # fmt: skip

    def robot(k: int, user: str, *extra: str) -> subprocess.Popen[bytes]:
        return spawn(
            "robot", "--id", str(k), "--connect", ep, "--system", "obs", "--user", user,
            "--password-file", str(tmp_path / user), *extra, log=tmp_path / f"{user}-{k}.err",
        )  # fmt: skip

    # users that are not robot 3 try its slot first: an observer, and a robot the fleet lacks
    squatters = [robot(3, "observer", "--join-timeout", "4"), robot(3, "robot9", "--join-timeout", "4")]
    real: list[subprocess.Popen[bytes]] = []
    try:
        codes = [p.wait(timeout=30) for p in squatters]
        real = [robot(k, f"robot{k}") for k in range(1, 5)]
        out, _ = sup.communicate(timeout=120)
        ended = [p.wait(timeout=30) for p in real]  # the run's end ends its robots (before any kill below)
    finally:
        for p in [sup, *squatters, *real]:
            if p.poll() is None:
                p.kill()
                p.wait()
    err = (tmp_path / "sup.err").read_text()
    assert sup.returncode == 0, err
    assert codes == [2, 2]
    for u in ("observer", "robot9"):
        assert "no answer" in (tmp_path / f"{u}-3.err").read_text()
    assert "already live" not in err and "robot 3 (bot3) joined" in err
    result = json.loads(out.decode().splitlines()[-1])
    assert result["steps"] == 15 and result["metrics"]["absent"] == []
    assert ended == [0, 0, 0, 0]

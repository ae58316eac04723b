"""Join floods are cheap to absorb (issue 21): a fleet run on loopback keeps its steps a second while
a real Zenoh session floods joins for live robots (multicast scouting off, explicit tcp/127.0.0.1
endpoints). The control is the same flood from the same process sent to a sink outside the fleet:
on a shared machine sending 5,000 frames a second costs CPU whoever receives them, and only what
the fleet pays for absorbing them is the supervisor's to answer for. Compared as medians of
alternating windows, so a busy machine's noise falls on both sides alike."""

from __future__ import annotations

import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("zenoh")

from mrcps.runtime.protocol import Keys
from mrcps.runtime.zenoh_transport import ZenohAuth, ZenohTransport
from tests.runtime.test_zenoh import free_port, spawn

pytestmark = [pytest.mark.network, pytest.mark.slow]

FLOODER = r"""
import sys, time
from mrcps.runtime.protocol import Keys, encode
from mrcps.runtime.session import KeyPair
from mrcps.runtime.zenoh_transport import ZenohAuth, ZenohTransport
fleet, sink, system, user, password, robots, rate = sys.argv[1:8]
auth = ZenohAuth(user=user, password=password) if user else None
to = {
    "fleet": ZenohTransport(["tcp/127.0.0.1:0"], [fleet], auth),
    "sink": ZenohTransport(["tcp/127.0.0.1:0"], [sink]),
}
keys, ids, dh = Keys(system), [int(k) for k in robots.split(",")], KeyPair().public_hex
# joins for live robots with fresh nonces: each one a second process claiming the slot
frames = [
    (keys.robot(k, "join"), b"\0" * 32 + encode({"robot": k, "nonce": f"flood{i}", "dh": dh, "program": False,
                                                 "previous": None, "batch": k}))
    for i in range(2000) for k in ids
]
while not all(t.peers() for t in to.values()):
    time.sleep(0.05)
print("ready", flush=True)
sent = 0
for line in sys.stdin:
    where, seconds = line.split()
    t, start, n = to[where], time.monotonic(), 0
    while (now := time.monotonic()) - start < float(seconds):
        if n < (now - start) * float(rate):
            key, frame = frames[sent % len(frames)]
            t.put(key, frame)
            n += 1
            sent += 1
        else:
            time.sleep(0.001)
    print(n, flush=True)
"""
SINK = r"""
import sys
from mrcps.runtime.zenoh_transport import ZenohTransport
t = ZenohTransport([sys.argv[1]])
got = [0]
t.subscribe(f"mrcps/{sys.argv[2]}/robot/*/join", lambda key, payload: got.__setitem__(0, got[0] + len(payload)))
sys.stdin.read()
"""
WINDOW = 1.5  # seconds a window (lists lost under congestion are sent again each second: step timeout 4 s)
ROUNDS = 6  # windows of each kind: the flood sent to the sink, and to the fleet
RATE = 5000  # joins a second while flooding: the 20,000 in 4 s


def _steps(times: list[tuple[float, int]], lock: threading.Lock, start: float, stop: float) -> float:
    with lock:
        inside = [(t, s) for t, s in times if start <= t <= stop]
    if len(inside) < 2:
        return 0.0
    return (inside[-1][1] - inside[0][1]) / (inside[-1][0] - inside[0][0])


@pytest.mark.parametrize("users", [False, True], ids=["open", "users"])
def test_a_join_flood_does_not_stall_the_run(tmp_path: Path, users: bool) -> None:
    """Open: a stranger floods joins for all four live robots. With ``--users``: robot 2's own
    credentials flood robot 2's key (once: 5,000 joins stalled the run for ~110 s)."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    system = "flood-users" if users else "flood-open"
    names = ["robot1", "robot2", "robot3", "robot4", "observer"]
    extra: list[str] = []
    if users:
        path = tmp_path / "users.txt"
        path.write_text("".join(f"{u}:pw-{u}\n" for u in names))
        for u in names:
            (tmp_path / u).write_text(f"pw-{u}\n")
        extra = ["--users", str(path)]
    sup = spawn(
        "supervisor", "fleet", "--listen", ep, "--steps", "1000000", "--step-timeout", "4", "--system", system,
        "--join-timeout", "60", *extra, log=tmp_path / "sup.err",
    )  # fmt: skip

    def credentials(user: str) -> list[str]:
        return ["--user", user, "--password-file", str(tmp_path / user)] if users else []

    robots = [
        spawn("robot", "--id", str(k), "--connect", ep, "--system", system, *credentials(f"robot{k}"),
              log=tmp_path / f"r{k}.err")
        for k in range(1, 5)
    ]  # fmt: skip
    # the same flood goes to the fleet or, in the control windows, to a sink outside it: the
    # difference is what the fleet pays for absorbing it (the sending costs the machine alike)
    sink_ep = f"tcp/127.0.0.1:{free_port()}"
    sink = subprocess.Popen([sys.executable, "-c", SINK, sink_ep, system], stdin=subprocess.PIPE)
    flood_as = ("robot2", "pw-robot2", "2") if users else ("", "", "1,2,3,4")
    flooder = subprocess.Popen(
        [sys.executable, "-c", FLOODER, ep, sink_ep, system, *flood_as, str(RATE)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    watcher = None
    times: list[tuple[float, int]] = []
    lock = threading.Lock()

    def on_list(key: str, payload: bytes) -> None:
        count = int.from_bytes(payload[:4], "big")
        step = int.from_bytes(payload[4 + 20 * count + 12 : 4 + 20 * count + 20], "little")  # the header's step
        with lock:
            times.append((time.monotonic(), step))

    try:
        auth = ZenohAuth(user="observer", password="pw-observer") if users else None
        deadline = time.monotonic() + 60
        while watcher is None:
            try:  # the supervisor's endpoint may not be listening yet
                watcher = ZenohTransport([f"tcp/127.0.0.1:{free_port()}"], [ep], auth)
            except Exception:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)
        watcher.subscribe(Keys(system).list, on_list)
        assert flooder.stdout is not None and flooder.stdin is not None
        assert flooder.stdout.readline().strip() == "ready"
        while not times or times[-1][1] < 40:  # joined, and past the first steps' compiling
            assert time.monotonic() < deadline and sup.poll() is None, (tmp_path / "sup.err").read_text()
            time.sleep(0.1)
        rates: dict[str, list[float]] = {"sink": [], "fleet": []}
        sent = 0
        for rounds in range(1, 2 * ROUNDS + 1):
            # six rounds decide; where the machine's noise leaves them off the mark, six more rounds
            # are measured and the medians taken over all twelve (more data, the same criterion)
            if rounds == ROUNDS + 1 and _within(rates):
                break
            for where in rates:
                start = time.monotonic()
                flooder.stdin.write(f"{where} {WINDOW}\n")
                flooder.stdin.flush()
                count = int(flooder.stdout.readline())
                sent += count if where == "fleet" else 0
                rates[where].append(_steps(times, lock, start, time.monotonic()))
        assert sup.poll() is None, (tmp_path / "sup.err").read_text()
    finally:
        if watcher is not None:
            watcher.close()
        for proc in [flooder, sink, sup, *robots]:
            if proc.poll() is None:
                proc.kill()
            proc.communicate()
    assert sent >= 0.8 * RATE * WINDOW * len(rates["fleet"])  # the flood went out
    # the flood must not stall the run (once, 5,000 joins stopped it for ~110 s): under it the fleet
    # keeps at least half the control's steps a second. The figure itself (within 20 % on a quiet
    # machine) is a measurement, not a test's to assert: on a loaded 2-core machine the medians of
    # six 1.5 s windows drift by 25 % between runs of the same code
    base, under = statistics.median(rates["sink"]), statistics.median(rates["fleet"])
    assert base > 0 and under >= 0.5 * base, rates


def _within(rates: dict[str, list[float]]) -> bool:
    """The fleet's median steps a second under the flood is within 20 % of the control's."""
    base, under = statistics.median(rates["sink"]), statistics.median(rates["fleet"])
    return base > 0 and abs(under - base) / base < 0.20

"""Golden runs: fixed runs of every kind whose outputs are kept, gzipped, as test data.

Each run is a real ``mrcps`` command line (a real process, in a scratch directory, with relative
file names so no path leaks into an output) or, for the in-process bus, the real supervisor and
robot processors. ``tests/test_golden.py`` runs them again and compares every output byte for
byte with the kept one: a refactoring that changes what a run computes, what it writes or what a
checkpoint holds fails there.

Record them again only when an output is meant to change (and say so in the change)::

    .venv/bin/python tests/golden/runs.py            # every run
    .venv/bin/python tests/golden/runs.py sim-fleet  # one

The outputs that hold floating-point numbers (positions, strengths, predictions) are byte-identical
only on a machine that computes them as the recording one did: numpy picks its SIMD code for
``sin``, ``cos`` and ``exp`` by CPU (AVX-512 or not), and a newer numpy may round otherwise.
``MACHINE.json`` keeps the recording machine's :func:`fingerprint`; elsewhere those runs are
skipped with a one-line reason (the others, bit strings only, are compared everywhere).

A checkpoint's ``mac`` is keyed with a random key made for the run, and its ``scenario_sha256``
hashes the program files' paths (another checkout, another digest), so both are replaced by
placeholders before the comparison; everything else is compared.
"""

from __future__ import annotations

import gzip
import io
import json
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
EXAMPLES = ROOT / "examples"
MRCPS = [sys.executable, "-m", "mrcps.cli"]
SCENARIOS = ("clyde", "clyde-demo", "clyde-random", "fleet", "fleet-motion", "fleet-nolock", "relay")

Outputs = dict[str, bytes]


def _cli(cwd: Path, *args: str) -> bytes:
    """Run ``mrcps ARGS`` in ``cwd``; its stdout (it must succeed)."""
    done = subprocess.run([*MRCPS, *args], cwd=cwd, capture_output=True, timeout=600, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"mrcps {' '.join(args)} failed ({done.returncode}):\n{done.stderr.decode()[-2000:]}")
    return done.stdout


def _unmac(data: bytes) -> bytes:
    """A checkpoint with its (randomly keyed) MAC and its scenario digest (which hashes the program
    files' paths, so it differs from one checkout to another) replaced by placeholders."""
    data = re.sub(rb'"mac": ?"[0-9a-f]+"', b'"mac": "<mac>"', data)
    return re.sub(rb'"scenario_sha256": ?"[0-9a-f]+"', b'"scenario_sha256": "<digest>"', data)


def sim_run(scenario: str) -> Callable[[Path], Outputs]:
    def run(cwd: Path) -> Outputs:
        out = _cli(cwd, "sim", scenario, "--steps", "60", "--seed", "5", "--trace", "t.jsonl", "--json")
        return {"stdout.jsonl": out, "trace.jsonl": (cwd / "t.jsonl").read_bytes()}

    return run


def core_run(cwd: Path) -> Outputs:
    feed = str(EXAMPLES / "clyde-feed.jsonl")
    out = _cli(cwd, "run", str(EXAMPLES / "clyde.prs"), "--feed", feed, "--repeat-feed", "--steps", "40", "--json")
    return {"stdout.jsonl": out}


OVERFLOW = """\
width 4
all:   **** / 0001 strength=1.0
one:   ***1 / 0010 strength=2.0 priority=1
two:   **1* / 0100 strength=3.0
four:  *1** / 1000 strength=4.0
eight: 1*** / 0011 strength=5.0
low:   00** / 1100 strength=2.5 priority=2
even:  ***0 / 0110 strength=0.5
pair:  **1*, ***1 / 1111 strength=1.5
"""


def core_overflow_run(cwd: Path) -> Outputs:
    """Eight productions that overflow a list of capacity 3, under every selection policy."""
    (cwd / "overflow.prs").write_text(OVERFLOW)
    got: Outputs = {}
    for policy in ("priority", "strength", "random", "bid"):
        out = _cli(
            cwd, "run", "overflow.prs", "--init", "0000", "--init", "1010", "--steps", "30", "--capacity", "3",
            "--policy", policy, "--seed", "3", "--json",
        )  # fmt: skip
        got[f"{policy}.jsonl"] = out
    return got


def inprocess_run(cwd: Path) -> Outputs:
    """The supervisor and four robot processors over the in-process bus, with checkpoints."""
    from mrcps.runtime.processor import RobotProcessor
    from mrcps.runtime.protocol import Keys
    from mrcps.runtime.supervisor import Supervisor
    from mrcps.runtime.transport import InProcessBus, InProcessTransport
    from mrcps.sim.scenario import load_scenario

    keys, bus, trace = Keys("golden"), InProcessBus(), io.StringIO()
    ck = cwd / "ck.json"
    sup = Supervisor(
        load_scenario("fleet"), InProcessTransport(bus), keys, seed=4, log=io.StringIO(), step_timeout=30,
        checkpoint=ck, checkpoint_every=10, trace=trace,
    )  # fmt: skip
    for k in range(1, sup.n + 1):
        RobotProcessor(InProcessTransport(bus), keys, k, log=io.StringIO()).begin()
    sup.wait_for_robots(5)
    records = sup.run(45)
    lines = "".join(json.dumps(r.to_json()) + "\n" for r in records)
    return {
        "trace.jsonl": trace.getvalue().encode(),
        "records.jsonl": lines.encode(),
        "ck.json": _unmac(ck.read_bytes()),
    }


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def zenoh_run(cwd: Path) -> Outputs:
    """``mrcps supervisor`` and one ``mrcps robot --id 1-4`` worker over Zenoh on loopback."""
    ep = f"tcp/127.0.0.1:{_free_port()}"
    common = ["--system", "golden", "--join-timeout", "120"]
    sup = subprocess.Popen(
        [*MRCPS, "supervisor", "fleet-nolock", "--listen", ep, "--steps", "40", "--seed", "8", "--step-timeout", "60",
         "--trace", "t.jsonl", "--checkpoint", "ck.json", "--checkpoint-every", "10", "--json", *common],
        cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    time.sleep(0.5)
    with (cwd / "robot.err").open("wb") as robot_err:
        robot = subprocess.Popen(
            [*MRCPS, "robot", "--id", "1-4", "--connect", ep, *common],
            cwd=cwd, stdout=subprocess.DEVNULL, stderr=robot_err,
        )  # fmt: skip
    try:
        out, err = sup.communicate(timeout=300)
        robot.wait(timeout=60)
    finally:
        for p in (sup, robot):
            if p.poll() is None:
                p.send_signal(signal.SIGKILL)
                p.communicate()
    if sup.returncode != 0:
        raise RuntimeError(f"supervisor failed ({sup.returncode}):\n{err.decode()[-2000:]}")
    return {
        "stdout.jsonl": out,
        "trace.jsonl": (cwd / "t.jsonl").read_bytes(),
        "ck.json": _unmac((cwd / "ck.json").read_bytes()),
    }


def learn_run(cwd: Path) -> Outputs:
    out = _cli(
        cwd, "learn", "clyde", "--from", str(EXAMPLES / "clyde-broken.prs"), "--episodes", "3", "--episode-steps",
        "120", "--restarts", "2", "--seed", "1", "--out", "learned.prs", "--json",
    )  # fmt: skip
    return {"stdout.json": out, "learned.prs": (cwd / "learned.prs").read_bytes()}


def xcs_run(cwd: Path) -> Outputs:
    out = _cli(cwd, "xcs", "mux6", "--problems", "1500", "--seed", "2", "--json", "--population-out", "pop.json")
    bw = _cli(cwd, "xcs", "mux11", "--problems", "1000", "--seed", "3", "--preset", "butz-wilson", "--json")
    return {"mux6.json": out, "pop.json": (cwd / "pop.json").read_bytes(), "mux11-bw.json": bw}


RUNS: dict[str, Callable[[Path], Outputs]] = {
    **{f"sim-{s}": sim_run(s) for s in SCENARIOS},
    "run-clyde": core_run,
    "run-overflow": core_overflow_run,
    "inprocess-fleet": inprocess_run,
    "zenoh-fleet-nolock": zenoh_run,
    "learn-clyde": learn_run,
    "xcs": xcs_run,
}
NETWORK = frozenset({"zenoh-fleet-nolock"})
#: the runs whose outputs hold no floating-point number: compared on every machine
EXACT = frozenset({"run-clyde", "run-overflow"})


def fingerprint() -> dict[str, object]:
    """What decides how this machine rounds the runs' floats: its architecture, numpy's version and
    the SIMD targets numpy dispatches to here."""
    import platform

    import numpy as np
    from numpy._core import _multiarray_umath as umath

    simd = sorted(k for k in umath.__cpu_dispatch__ if umath.__cpu_features__.get(k))
    return {"machine": platform.machine(), "numpy": np.__version__, "simd": simd}


def recorded_fingerprint() -> dict[str, object] | None:
    """The recording machine's :func:`fingerprint` (``None`` if none was kept)."""
    path = HERE / "MACHINE.json"
    return json.loads(path.read_text()) if path.exists() else None


def produce(name: str) -> Outputs:
    """The outputs of run ``name``, made in a scratch directory."""
    with tempfile.TemporaryDirectory(prefix=f"golden-{name}-") as tmp:
        return RUNS[name](Path(tmp))


def kept(name: str) -> Outputs:
    """The outputs kept for run ``name``."""
    return {p.name[: -len(".gz")]: gzip.decompress(p.read_bytes()) for p in sorted((HERE / name).glob("*.gz"))}


def record(name: str) -> None:
    folder = HERE / name
    folder.mkdir(exist_ok=True)
    for old in folder.glob("*.gz"):
        old.unlink()
    for file, data in produce(name).items():
        (folder / f"{file}.gz").write_bytes(gzip.compress(data, compresslevel=9, mtime=0))
    print(f"recorded {name}", file=sys.stderr)


if __name__ == "__main__":
    for run_name in sys.argv[1:] or RUNS:
        record(run_name)
    (HERE / "MACHINE.json").write_text(json.dumps(fingerprint(), indent=1) + "\n")

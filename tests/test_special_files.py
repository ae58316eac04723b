"""Every file the command line reads refuses a FIFO and /dev/zero at once: exit 2, one line naming
the path (and the option), never a hang or a MemoryError; and SIGTERM ends ``mrcps robot``.

Each command runs in a subprocess with a timeout, so a regression fails instead of hanging the suite.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import ROOT

MRCPS = [sys.executable, "-m", "mrcps.cli"]
CLYDE = str(ROOT / "examples" / "clyde.prs")
#: seconds a refusal may take (a subprocess start is about one): a hang fails here
TIMEOUT = 30


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(params=["fifo", "dev-zero"])
def special(request: pytest.FixtureRequest, tmp_path: Path) -> tuple[str, str]:
    """A FIFO (no writer: reading it blocks for ever) or /dev/zero (reading it never ends), and the
    kind the refusal names."""
    if request.param == "dev-zero":
        return "/dev/zero", "a character device"
    path = tmp_path / "in.fifo"
    os.mkfifo(path)
    return str(path), "a FIFO"


def refused(argv: list[str], path: str, kind: str, option: str | None = None) -> str:
    """Run ``mrcps ARGV``: it must exit 2 within TIMEOUT with one stderr line naming path and kind."""
    start = time.monotonic()
    try:
        done = subprocess.run([*MRCPS, *argv], cwd=ROOT, capture_output=True, text=True, timeout=TIMEOUT,
                              stdin=subprocess.DEVNULL)  # fmt: skip
    except subprocess.TimeoutExpired:
        pytest.fail(f"mrcps {' '.join(argv)} still running after {TIMEOUT} s (blocked reading {path})")
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2, done.stderr
    assert len(lines) == 1, done.stderr
    assert path in lines[0] and f"not a regular file ({kind})" in lines[0], lines[0]
    if option is not None:
        assert option in lines[0], lines[0]
    assert "Traceback" not in done.stderr and "MemoryError" not in done.stderr
    assert time.monotonic() - start < TIMEOUT
    return lines[0]


def fifo_named(tmp_path: Path, name: str) -> str:
    path = tmp_path / name
    os.mkfifo(path)
    return str(path)


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "{}"],
        ["check", "{}"],
        ["fmt", "{}"],
        ["expand", "{}"],
        ["run", CLYDE, "--feed", "{}", "--steps", "2"],
        ["export", "{}", "--mcap", "{out}/o.mcap"],
        ["replay", "{}", "--plot", "{out}/o.png"],
    ],
    ids=["run", "check", "fmt", "expand", "run-feed", "export", "replay"],
)
def test_rule_feed_and_trace_files_refuse_a_fifo_and_dev_zero(
    argv: list[str], special: tuple[str, str], tmp_path: Path
) -> None:
    path, kind = special
    refused([a.format(path, out=tmp_path) for a in argv], path, kind)


@pytest.mark.parametrize(
    ("name", "argv"),
    [
        ("system.toml", ["run", "{}"]),
        ("system.toml", ["check", "{}"]),
        ("scenario.toml", ["sim", "{}"]),
        ("scenario.toml", ["compare", "{}", "--seeds", "1"]),
        ("trace.jsonl", ["view", "{}"]),
        ("pop.csv", ["xcs", "mux6", "--population-in", "{}"]),
        ("pop.json", ["xcs", "mux6", "--population-in", "{}"]),
    ],
)
def test_toml_trace_and_population_fifos_are_refused(name: str, argv: list[str], tmp_path: Path) -> None:
    path = fifo_named(tmp_path, name)
    refused([a.format(path) for a in argv], path, "a FIFO")


@pytest.mark.network
@pytest.mark.parametrize("option", ["--users", "--replay-absences", "--resume", "--key"])
def test_supervisor_files_refuse_a_fifo_and_dev_zero(option: str, special: tuple[str, str]) -> None:
    path, kind = special
    argv = ["supervisor", "fleet", "--listen", f"tcp/127.0.0.1:{free_port()}", "--join-timeout", "20", option, path]
    refused(argv, path, kind, option if option != "--resume" else None)


@pytest.mark.network
@pytest.mark.parametrize("option", ["--program", "--password-file", "--supervisor-key"])
def test_robot_files_refuse_a_fifo_and_dev_zero(option: str, special: tuple[str, str]) -> None:
    path, kind = special
    argv = ["robot", "--id", "1", "--connect", f"tcp/127.0.0.1:{free_port()}", "--join-timeout", "20", option, path]
    if option == "--password-file":
        argv += ["--user", "robot1"]
    refused(argv, path, kind, option if option != "--program" else None)


@pytest.mark.network
@pytest.mark.parametrize("command", ["robot", "supervisor"])
def test_sigterm_ends_a_process_that_is_still_joining(command: str) -> None:
    # no peer answers: each waits for the join (60 s); SIGTERM must end it now
    port = free_port()
    if command == "robot":
        argv = ["robot", "--id", "1", "--connect", f"tcp/127.0.0.1:{port}", "--join-timeout", "60"]
    else:
        argv = ["supervisor", "fleet", "--listen", f"tcp/127.0.0.1:{port}", "--join-timeout", "60"]
    proc = subprocess.Popen([*MRCPS, *argv], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(3)  # imported, session open, joining
        assert proc.poll() is None
        proc.send_signal(signal.SIGTERM)
        start = time.monotonic()
        code = proc.wait(timeout=10)
        assert time.monotonic() - start < 10
        assert code in (128 + signal.SIGTERM, -signal.SIGTERM)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()

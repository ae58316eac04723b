"""Helpers: start ``mrcps view`` as a real process and read the URL it prints first."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

MRCPS = [sys.executable, "-m", "mrcps.cli"]


def start_view(*args: str, log: Path, timeout: float = 60) -> tuple[subprocess.Popen[bytes], str]:
    """Start ``mrcps view ARGS`` (stderr to ``log``); the process and the URL from its first stdout line."""
    with log.open("wb") as err:
        proc = subprocess.Popen([*MRCPS, "view", *args], stdout=subprocess.PIPE, stderr=err)
    assert proc.stdout is not None
    first: list[bytes] = []
    reader = threading.Thread(target=lambda: first.append(proc.stdout.readline()), daemon=True)  # type: ignore[union-attr]
    reader.start()
    reader.join(timeout)
    if not (first and first[0].startswith(b"http://127.0.0.1:")):
        proc.kill()
        proc.wait()
        proc.stdout.close()
        raise AssertionError(f"mrcps view printed no URL: {log.read_text()}")
    return proc, first[0].decode().strip()


@contextmanager
def serving(*args: str, log: Path, timeout: float = 60) -> Iterator[str]:
    """Run ``mrcps view ARGS`` until the block ends; yield the URL from its first stdout line."""
    proc, url = start_view(*args, log=log, timeout=timeout)
    try:
        yield url
    finally:
        proc.terminate()
        code = proc.wait(30)
        proc.stdout.close()  # type: ignore[union-attr]
        assert code == 0, log.read_text()  # SIGTERM stops the server cleanly


def trace_lines(path: Path) -> list[dict[str, Any]]:
    """The step lines of a trace file (a header line, without ``step``, is skipped)."""
    lines = [json.loads(x) for x in path.read_text().splitlines() if x.strip()]
    return [x for x in lines if "step" in x]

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


@contextmanager
def serving(*args: str, log: Path, timeout: float = 60) -> Iterator[str]:
    """Run ``mrcps view ARGS`` until the block ends; yield the URL from its first stdout line."""
    with log.open("wb") as err:
        proc = subprocess.Popen([*MRCPS, "view", *args], stdout=subprocess.PIPE, stderr=err)
    assert proc.stdout is not None
    first: list[bytes] = []
    reader = threading.Thread(target=lambda: first.append(proc.stdout.readline()), daemon=True)  # type: ignore[union-attr]
    reader.start()
    reader.join(timeout)
    try:
        assert first and first[0].startswith(b"http://127.0.0.1:"), log.read_text()
        yield first[0].decode().strip()
    finally:
        proc.terminate()
        code = proc.wait(30)
        proc.stdout.close()
        assert code == 0, log.read_text()  # SIGTERM stops the server cleanly


def trace_lines(path: Path) -> list[dict[str, Any]]:
    """The step lines of a trace file (a header line, without ``step``, is skipped)."""
    lines = [json.loads(x) for x in path.read_text().splitlines() if x.strip()]
    return [x for x in lines if "step" in x]

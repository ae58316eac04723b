"""The first run of a numba-compiled path says so on stderr, once; a cached run says nothing."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("numba")

MATCHER = (
    "import numpy as np\n"
    "from mrcps import _kernels as K\n"
    "print(K.content_hash(np.zeros((3, 1), dtype=np.uint64)), K.content_hash(np.ones((2, 1), dtype=np.uint64)))\n"
)
XCS = (
    "import numpy as np\n"
    "from mrcps.xcs import _kernels as K\n"
    "z = np.zeros(2)\n"
    "print(K.deletion_index(z, np.ones(2, dtype=np.int64), np.ones(2), np.zeros(2, dtype=np.int64), 2, 20, 0.1, 0.5))\n"
)


def _run(code: str, cache: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    command = [sys.executable, "-c", code]
    return subprocess.run(command, capture_output=True, text=True, env=env, timeout=300, check=True)


@pytest.mark.parametrize(("code", "what"), [(MATCHER, "the matcher's kernels"), (XCS, "the XCS helpers")])
def test_a_first_compile_is_announced_once_on_stderr(code: str, what: str, tmp_path: Path) -> None:
    first = _run(code, tmp_path)
    line = f"compiling {what} (numba, first run; cached afterwards) ..."
    assert first.stderr.splitlines().count(line) == 1, first.stderr
    assert "compiling" not in first.stdout  # stdout carries results only
    again = _run(code, tmp_path)
    assert "compiling" not in again.stderr and again.stdout == first.stdout

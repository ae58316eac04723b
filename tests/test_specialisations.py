"""The paths a user runs compile each numba kernel once: no specialisation that no caller needs.

A kernel compiled twice in one run doubles its share of the first run (``benchmarks/compile_time.py``):
a counter typed as the literal 0 (``Literal[int](0)``) beside ``int64``, an ``int32`` index beside an
``int64`` one, a read-only posting beside a writable list.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from mrcps.resources import example_path

pytest.importorskip("numba")

# the user's paths in one process: XCS on a multiplexer, the numba matcher on a list from --init
# (writable rows) and on a feed (read-only postings, each seen more than once); then every kernel's
# signatures
PATHS = """
import json, sys
from numba.core.registry import CPUDispatcher
from mrcps.cli import main
clyde, feed = sys.argv[1], sys.argv[2]
main(["xcs", "mux6", "--problems", "30", "--json"])
main(["run", clyde, "--init", "00110", "--steps", "3", "--matcher", "numba", "--quiet"])
main(["run", clyde, "--feed", feed, "--repeat-feed", "--steps", "40", "--matcher", "numba", "--quiet"])
from mrcps import _kernels
from mrcps.xcs import _fast
signatures = {
    f"{module.__name__}.{name}": [str(s) for s in value.signatures]
    for module in (_kernels, _fast)
    for name, value in vars(module).items()
    if isinstance(value, CPUDispatcher)
}
print(json.dumps(signatures))
"""


@pytest.mark.slow
def test_each_kernel_a_path_runs_is_compiled_once(tmp_path: Path) -> None:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}  # a fresh cache: every kernel is compiled here
    command = [sys.executable, "-c", PATHS, str(example_path("clyde.prs")), str(example_path("clyde-feed.jsonl"))]
    done = subprocess.run(command, capture_output=True, text=True, env=env, timeout=600, check=True)
    signatures = json.loads(done.stdout.splitlines()[-1])
    compiled = {name: sigs for name, sigs in signatures.items() if sigs}
    assert "mrcps.xcs._fast.run_mux" in compiled and "mrcps._kernels.union_probing" in compiled
    assert {name: sigs for name, sigs in compiled.items() if len(sigs) > 1} == {}
    assert not [name for name, sigs in compiled.items() if "Literal" in sigs[0]]
    # a set of one-word messages does not compile the kernels of wider ones
    assert "mrcps._kernels._match_words" not in compiled and "mrcps._kernels.conditions_of_words" not in compiled

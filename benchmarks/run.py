"""Run the mrcps benchmarks as a script: ``python benchmarks/run.py [paper|cover|fleet|scale|all] [--json]``.

The same as ``mrcps bench``; figures are printed, never asserted. See README.md beside this file.
"""

from __future__ import annotations

import sys

from mrcps.cli import main

if __name__ == "__main__":
    raise SystemExit(main(["bench", *sys.argv[1:]]))

"""The distributed benchmark runs as documented: API and CLI paths, repeated runs combined."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import ROOT

pytestmark = [pytest.mark.network, pytest.mark.slow]


def run_benchmark(*args: str) -> dict[str, object]:
    script = str(ROOT / "benchmarks" / "distributed.py")
    done = subprocess.run(
        [sys.executable, script, "--sizes", "4", "--workers", "1", *args, "--json"],
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    (line,) = done.stdout.splitlines()  # one JSON line per size and worker count, nothing else
    return json.loads(line)


def test_repeated_api_runs_are_combined_into_medians() -> None:
    r = run_benchmark("--steps", "60", "--repeat", "2")  # enough steps to time (a figure under 20 ms is null)
    assert r["repeats"] == 2 and r["same_metrics"] is True and r["absences"] == []
    runs = r["distributed_steps_per_s_runs"]
    assert isinstance(runs, list) and len(runs) == 2 and all(x > 0 for x in runs)
    lo, hi = r["distributed_over_in_process_range"]  # type: ignore[misc]
    assert lo <= r["distributed_over_in_process"] <= hi  # type: ignore[operator]


def test_the_cli_path_runs_the_supervisor_and_robot_commands() -> None:
    r = run_benchmark("--steps", "20", "--cli")
    assert r["path"] == "cli" and r["worker_processes"] == 1
    assert r["same_metrics"] is True and r["absences"] == []
    assert r["distributed_steps_per_s"] > 0 and r["in_process_steps_per_s"] > 0  # type: ignore[operator]

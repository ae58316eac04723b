"""Golden runs: every kind of run gives, byte for byte, the outputs kept in ``tests/golden``.

They were recorded before the parts of the simulation, the supervisor and the engine were
reshaped (issue 22), and every such move must leave them unchanged: a trace line, a metric, a
checkpoint field, a learned production or an XCS population that differs fails here, with the
first line that differs. ``tests/golden/runs.py`` says how the runs are made and how to record
them again when an output is meant to change.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "golden"))

import runs


def first_difference(name: str, want: bytes, got: bytes) -> str:
    a, b = want.decode("utf-8", "replace").splitlines(), got.decode("utf-8", "replace").splitlines()
    for i, (x, y) in enumerate(zip(a, b, strict=False), 1):
        if x != y:
            return f"{name} line {i} differs:\n  kept: {x[:600]}\n  made: {y[:600]}"
    return f"{name}: kept {len(a)} lines, made {len(b)}"


def _param(name: str) -> object:
    marks = [pytest.mark.network, pytest.mark.slow] if name in runs.NETWORK else []
    return pytest.param(name, marks=marks, id=name)


@pytest.mark.parametrize("name", [_param(n) for n in runs.RUNS])
def test_the_run_gives_the_kept_outputs(name: str) -> None:
    if name in runs.NETWORK:
        pytest.importorskip("zenoh")
    here, there = runs.fingerprint(), runs.recorded_fingerprint()
    if name not in runs.EXACT and here != there:
        pytest.skip(f"floats recorded on {there}, this machine is {here}: only bit-exact runs compare")
    kept = runs.kept(name)
    assert kept, f"no kept outputs for {name}: record them with tests/golden/runs.py {name}"
    made = runs.produce(name)
    assert sorted(made) == sorted(kept)
    for file, want in kept.items():
        assert made[file] == want, first_difference(f"{name}/{file}", want, made[file])


def test_the_recording_machine_is_kept() -> None:
    assert runs.recorded_fingerprint() is not None, "record the runs with tests/golden/runs.py"


def test_every_kept_folder_is_a_run() -> None:
    folders = {p.name for p in runs.HERE.iterdir() if p.is_dir() and not p.name.startswith("__")}
    assert folders == set(runs.RUNS)

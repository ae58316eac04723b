"""benchmarks/xcs_peers.py: its measure, and a tiny run against each peer that is installed."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import xcs_peers


def test_first_point_after_which_the_curve_stays_full() -> None:
    curve = np.ones(300)
    assert xcs_peers.first_stays_full(curve) == 50
    curve[120] = 0.9  # between two recorded points (every 50th): not seen
    assert xcs_peers.first_stays_full(curve) == 50
    curve[149] = 0.98
    assert xcs_peers.first_stays_full(curve) == 200
    assert xcs_peers.first_stays_full(np.zeros(300)) == 300  # never: the run's length
    flags = np.array([1] * 60 + [0] + [1] * 139, dtype=np.int8)
    assert xcs_peers.first_stays_full(xcs_peers._moving(flags)) == 150  # the window holds the error to 110


def test_mrcps_flags_are_the_exploit_problems() -> None:
    flags, seconds = xcs_peers.mrcps_flags(6, 300, 0)
    assert flags.shape == (300,) and set(np.unique(flags).tolist()) <= {0, 1} and seconds > 0


@pytest.mark.parametrize("peer", ["xcsf", pytest.param("skXCS", marks=pytest.mark.slow)])
def test_a_peer_runs_when_installed(peer: str) -> None:
    if importlib.util.find_spec(peer) is None:
        pytest.skip(f"{peer} is not installed (the bench extra)")
    if peer == "xcsf":
        flags, _ = xcs_peers.xcsf_flags(6, 200, 0)
        assert flags.shape == (200,) and flags[-50:].mean() > 0.5
    else:
        curve, _ = xcs_peers.skxcs_curve(6, 100, 0)
        assert len(curve) == 100 and 0.0 <= curve[-1] <= 1.0

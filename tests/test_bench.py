"""Benchmark workloads are what they claim, and CLIPS computes the same steps as the engine."""

from __future__ import annotations

import io
import json

import pytest
from conftest import systems
from hypothesis import given, settings

from mrcps import ProductionSystem
from mrcps.bench import ClipsRunner, fleet_workload, paper_workload, run_benchmarks
from mrcps.matching import CompiledSet
from mrcps.message_list import rows_to_ints

clips = pytest.importorskip("clips")


@settings(max_examples=40)
@given(systems(max_width=12, max_productions=10))
def test_clips_rules_compute_the_same_step_as_the_engine(case) -> None:  # type: ignore[no-untyped-def]
    ps, messages = case
    system = ProductionSystem(ps)
    system.reset(messages)
    assert ClipsRunner(ps).step(sorted(set(messages))) == system.step().messages


def test_paper_workload_is_clyde_with_camera_messages() -> None:
    ps, feed = paper_workload()
    assert len(ps) == 7 and ps.width == 5
    posts = [feed.post(t) for t in range(100)]
    assert all(len(p) == 1 and 0 <= p[0] < 8 for p in posts)  # one 00*** message per step
    assert len({p[0] for p in posts}) == 8


@pytest.mark.slow
def test_fleet_workload_matches_its_description() -> None:
    w = fleet_workload()
    ps = w.productions
    assert len(ps) == 255 * 64 and ps.width == 26
    compiled = CompiledSet.build(ps)
    assert len(compiled.masks) == 16
    rows = w.postings[0]
    assert rows.shape == (4096, 1)
    first = [(p.conditions[0].mask, p.conditions[0].value) for p in ps]
    by_mask: dict[int, set[int]] = {}
    for mask, value in first:
        by_mask.setdefault(mask, set()).add(value)
    hits = sum(any(m & mask in values for mask, values in by_mask.items()) for m in rows_to_ints(rows))
    assert hits >= 2048
    system = ProductionSystem(ps)
    assert system.matcher_name == "numba"
    system.reset(rows)
    # agreement of the fast path with the hash matcher on the real workload
    fast = system.step(w.postings[1])
    slow = ProductionSystem(ps, matcher="hash")
    slow.reset(rows)
    assert slow.step(w.postings[1]).messages == fast.messages


def test_run_benchmarks_prints_one_json_line_per_workload() -> None:
    out = io.StringIO()
    run_benchmarks("paper", seconds=0.05, clips=True, as_json=True, out=out)
    (line,) = out.getvalue().splitlines()
    result = json.loads(line)
    assert result["workload"] == "paper" and result["matcher"] == "hash"
    assert result["engine_steps_per_s"] > 0 and result["reference_steps_per_s"] > 0 and result["clips_steps_per_s"] > 0


def test_a_cli_rate_that_cannot_be_measured_is_null_not_absurd(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # a loaded machine: the long run takes no longer than start-up (issue 20: 18079000000000.0 steps/s)
    from mrcps.bench import _cli_rate, format_figures

    ps, feed = paper_workload(steps=8)
    calls: list[int] = []

    def wall(prs, jsonl, steps):  # type: ignore[no-untyped-def]
        assert prs.exists() and jsonl.exists()
        calls.append(steps)
        return 0.25

    rate, startup = _cli_rate(ps, feed, 100, repeats=1, wall=wall)
    assert startup == 0.25 and rate.per_second is None and rate.reason
    assert max(calls) > 101  # tried again with more steps before giving up
    text = format_figures({"cli_run_steps_per_s": rate.rounded(), "unmeasurable": {"cli_run_steps_per_s": rate.reason}})
    assert text.startswith("cli_run_steps_per_s=unmeasurable (") and "e+" not in text


def test_bench_json_is_null_and_text_says_unmeasurable(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import mrcps.bench as bench

    monkeypatch.setattr(bench, "_cli_seconds", lambda prs, jsonl, steps: 0.1)  # the real engine, a frozen clock
    out = io.StringIO()
    run_benchmarks("paper", seconds=0.01, clips=False, as_json=True, out=out)
    result = json.loads(out.getvalue())
    assert result["cli_run_steps_per_s"] is None and result["engine_over_cli_run"] is None
    assert "cli_run_steps_per_s" in result["unmeasurable"] and result["engine_steps_per_s"] > 0
    out = io.StringIO()
    run_benchmarks("paper", seconds=0.01, clips=False, out=out)
    assert "cli_run_steps_per_s=unmeasurable (" in out.getvalue()

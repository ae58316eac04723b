"""The benchmarks (``mrcps bench``; see ``benchmarks/README.md``): the workloads of
:mod:`mrcps.bench_workloads` (``paper``, ``fleet``, ``scale``, and the ``cover`` check), measured.

For each workload the engine (``auto`` matcher), the reference matcher and, when
clipspy is installed, CLIPS (one defrule per production over ordered facts) run the
same steps; figures are printed, never asserted. Speed targets hold on the path a user
runs, not only on an inner API: each workload is also written to files (the production
set as ``.prs``, its postings as a feed ``.jsonl``) and timed through the real
``mrcps run FILE.prs --feed FEED.jsonl --repeat-feed --steps N --quiet`` process, its
start-up reported apart.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from mrcps.array_matcher import MEMO_BYTES
from mrcps.bench_workloads import (
    FleetWorkload,
    RowsFeed,
    fleet_shaped_patterns,
    fleet_workload,
    paper_workload,
    write_workload,
)
from mrcps.production import ProductionSet
from mrcps.sim.timing import MIN_SECONDS, Rate, measure_rate, ratio
from mrcps.system import ProductionSystem

#: the least extra time of the longer ``mrcps run`` over start-up a CLI rate is computed from
_CLI_MIN_SECONDS = 0.05

__all__ = ["FleetWorkload", "fleet_workload", "format_figures", "paper_workload", "run_benchmarks", "write_workload"]


def cover_benchmark(count: int = 10_000, n: int = 64) -> dict[str, Any]:
    """Seconds that :func:`mrcps.covers` takes on ``count`` fleet-shaped patterns of width ``n``."""
    from mrcps.analysis.cover import covers

    patterns = fleet_shaped_patterns(count, n)
    start = time.perf_counter()
    result = covers(patterns, n)
    return {
        "workload": "cover",
        "patterns": count,
        "width": n,
        "covered": result.covered,
        "seconds": round(time.perf_counter() - start, 3),
    }


def _cli_seconds(prs: Path, jsonl: Path, steps: int) -> float:
    """Wall-clock seconds of one ``mrcps run PRS --feed JSONL --repeat-feed --steps N --quiet`` process."""
    cmd = [sys.executable, "-m", "mrcps.cli", "run", str(prs), "--feed", str(jsonl), "--repeat-feed"]
    start = time.perf_counter()
    subprocess.run([*cmd, "--steps", str(steps), "--quiet"], check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def _cli_rate(
    ps: ProductionSet,
    feed: RowsFeed,
    steps: int,
    repeats: int = 3,
    wall: Callable[[Path, Path, int], float] | None = None,
) -> tuple[Rate, float]:
    """Steps per second of the ``mrcps run`` process beyond its first step, and its start-up.

    Start-up is a run of one step (interpreter, imports, reading and compiling the files,
    loading compiled kernels, the first step); the rate divides the further ``steps`` by the
    extra time of a run of ``steps + 1`` (medians of ``repeats`` runs). When that extra time is
    too short to measure (a busy machine can make it zero or less) the run is repeated with more
    steps, and the rate is unmeasurable (:class:`~mrcps.sim.timing.Rate` ``None``) if it stays so.
    ``wall(prs, jsonl, steps)`` times one process (default :func:`_cli_seconds`).
    """
    wall = wall or _cli_seconds
    with tempfile.TemporaryDirectory(prefix="mrcps-bench-") as tmp:
        prs, jsonl = write_workload(ps, feed, tmp)
        wall(prs, jsonl, 1)  # warm the file cache and numba's kernel cache
        startup = sorted(wall(prs, jsonl, 1) for _ in range(repeats))[repeats // 2]

        def extra(n: int) -> float:
            return sorted(wall(prs, jsonl, n + 1) for _ in range(repeats))[repeats // 2] - startup

        rate = measure_rate(extra, steps, min_seconds=_CLI_MIN_SECONDS, max_work=100 * steps)
    return rate, startup


def _rate(step: Callable[[], object], seconds: float, min_steps: int = 3) -> tuple[float, int]:
    """Steps per second of ``step`` over at least ``seconds`` (never less than
    :data:`~mrcps.sim.timing.MIN_SECONDS`, so the rate is measured) and ``min_steps`` calls."""
    seconds = max(seconds, MIN_SECONDS)
    n, start = 0, time.perf_counter()
    while True:
        step()
        n += 1
        elapsed = time.perf_counter() - start
        if elapsed >= seconds and n >= min_steps:
            return n / elapsed, n


def _engine_rate(
    ps: ProductionSet, feed: RowsFeed, matcher: str, seconds: float, warm: int = 3, memo_bytes: int = MEMO_BYTES
) -> tuple[float, int]:
    system = ProductionSystem(ps, matcher=matcher, memo_bytes=memo_bytes)
    run = system.run((), feed, max_steps=10**12)
    for _ in range(warm):
        next(run)
    return _rate(lambda: next(run), seconds)


class ClipsRunner:
    """The same production set as CLIPS defrules over ordered facts ``(m b1 … bn)``.

    A step resets the fact base, asserts the list as facts, and runs; each activated
    rule calls back ``post`` with its action, so the new list is the set of posted actions.
    """

    def __init__(self, ps: ProductionSet) -> None:
        import clips

        self.env = clips.Environment()
        self.width = ps.width
        self._posted: set[str] = set()
        posted = self._posted

        def post(action: object) -> None:
            posted.add(str(action)[1:])

        self.env.define_function(post, "post")
        for i, p in enumerate(ps):
            lhs = []
            for c in p.conditions:
                fact = "(m " + " ".join("?" if ch == "*" else ch for ch in c.pattern) + ")"
                lhs.append(f"(not {fact})" if c.negated else fact)
            self.env.build(f"(defrule r{i} {' '.join(lhs)} => (post b{p.action}))")

    def step(self, messages: list[str]) -> list[str]:
        """Assert the list, fire every satisfied rule once, return the posted actions."""
        env = self.env
        self._posted.clear()
        if not messages:  # nothing fires on an empty list (paper §II)
            return []
        env.reset()
        if messages:
            env.load_facts(" ".join("(m " + " ".join(m) + ")" for m in messages))
        env.run()
        return sorted(self._posted)


def _clips_rate(ps: ProductionSet, feed: RowsFeed, seconds: float) -> tuple[float, int, float] | None:
    try:
        import clips  # noqa: F401
    except ImportError:
        return None
    t0 = time.perf_counter()
    runner = ClipsRunner(ps)
    build = time.perf_counter() - t0
    state: dict[str, Any] = {"t": 0, "list": []}

    def one() -> None:
        t = state["t"]
        posted = feed.post(t)
        ext = [format(int(v), f"0{ps.width}b") for v in np.asarray(posted).reshape(-1)]
        state["list"] = sorted(set(runner.step(state["list"])) | set(ext))
        state["t"] = t + 1

    rate, n = _rate(one, seconds, min_steps=2)
    return rate, n, build


def _measure(
    name: str, ps: ProductionSet, feed: RowsFeed, seconds: float, clips: bool, ref_seconds: float
) -> dict[str, Any]:
    system = ProductionSystem(ps)
    unmeasurable: dict[str, str] = {}
    engine, n_engine = _engine_rate(ps, feed, "auto", seconds)
    ref, n_ref = _engine_rate(ps, feed, "reference", ref_seconds, warm=0)
    result: dict[str, Any] = {
        "workload": name,
        "productions": len(ps),
        "width": ps.width,
        "matcher": system.matcher_name,
        "engine_steps_per_s": round(engine, 1),
        "engine_steps": n_engine,
        "reference_steps_per_s": round(ref, 3),
        "reference_steps": n_ref,
        "speedup_vs_reference": ratio(engine, ref, 1),
    }
    if name == "fleet":
        numpy_rate, _ = _engine_rate(ps, feed, "numpy", seconds)
        result["numpy_steps_per_s"] = round(numpy_rate, 1)
        # every posting prepared afresh, as for a world that never posts the same thing twice
        fresh, _ = _engine_rate(ps, feed, "auto", seconds, memo_bytes=0)
        result["engine_fresh_postings_steps_per_s"] = round(fresh, 1)
    cli_rate, startup = _cli_rate(ps, feed, max(100, int(engine * seconds)))
    cli = cli_rate.per_second
    result["cli_run_steps_per_s"] = cli_rate.rounded(1)
    result["cli_run_steps"] = cli_rate.work
    result["cli_startup_s"] = round(startup, 2)
    result["engine_over_cli_run"] = ratio(engine, cli)
    if cli_rate.reason is not None:
        unmeasurable["cli_run_steps_per_s"] = cli_rate.reason
    if clips:
        c = _clips_rate(ps, feed, ref_seconds)
        if c is None:
            result["clips"] = "clipspy not installed (pip install 'mrcps[bench]')"
        else:
            result["clips_steps_per_s"] = round(c[0], 3)
            result["clips_steps"] = c[1]
            result["clips_build_s"] = round(c[2], 2)
            result["speedup_vs_clips"] = ratio(engine, c[0], 1)
            result["cli_run_speedup_vs_clips"] = ratio(cli, c[0], 1)
    if unmeasurable:
        # a figure that could not be measured is null in JSON and "unmeasurable (reason)" in text
        result["unmeasurable"] = unmeasurable
    return result


def run_benchmarks(
    workload: str = "all", *, seconds: float = 2.0, clips: bool = True, as_json: bool = False, out: TextIO = sys.stdout
) -> list[dict[str, Any]]:
    """Run the chosen workloads and print one line (or JSON object) per workload."""
    results = []
    if workload in ("paper", "all"):
        ps, feed = paper_workload()
        results.append(_measure("paper", ps, feed, seconds, clips, seconds))
        _emit(results[-1], as_json, out)
    if workload in ("cover", "all"):
        results.append(cover_benchmark())
        _emit(results[-1], as_json, out)
    if workload in ("fleet", "all"):
        print("building the fleet workload ...", file=sys.stderr)
        w = fleet_workload()
        results.append(_measure("fleet", w.productions, w.feed, seconds, clips, seconds))
        _emit(results[-1], as_json, out)
    if workload in ("scale", "all"):
        from mrcps.sim.scale import ROBOTS, measure_scale

        for r in ROBOTS:
            results.append(measure_scale(r, seconds=seconds))
            _emit(results[-1], as_json, out)
    return results


def _emit(result: dict[str, Any], as_json: bool, out: TextIO) -> None:
    if as_json:
        out.write(json.dumps(result) + "\n")
    else:
        out.write(format_figures(result) + "\n")
    out.flush()


def format_figures(result: dict[str, Any]) -> str:
    """One text line ``key=value …``; a figure that is ``None`` reads ``unmeasurable (reason)``, the reason
    taken from ``result["unmeasurable"][key]``.

    Examples:
        >>> format_figures({"steps": 3, "rate": None, "unmeasurable": {"rate": "too fast"}})
        'steps=3 rate=unmeasurable (too fast)'
    """
    reasons = result.get("unmeasurable", {})
    parts = []
    for k, v in result.items():
        if k == "unmeasurable":
            continue
        parts.append(f"{k}=unmeasurable ({reasons.get(k, 'no time to measure')})" if v is None else f"{k}={v}")
    return " ".join(parts)

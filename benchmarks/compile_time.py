"""First-run (numba compile) and cached start-up of the command-line paths that run compiled code.

Each path is the real ``mrcps`` command line (``mrcps.cli.main`` in a child process), run first
with a fresh, empty ``NUMBA_CACHE_DIR`` (numba compiles every kernel the path calls) and then
again with that cache warm (numba loads them). For each run it prints the wall time and the
child's CPU time (user + sys from ``resource.getrusage(RUSAGE_CHILDREN)``: on a shared machine
far steadier than wall time), and for the first run the CPU time numba spent compiling each
kernel, exclusive of the kernels it compiled on the way (from the ``numba:compile`` events),
with the specialisations (signatures) each kernel holds at the end of the run.

Paths:

* ``xcs-mux6``: ``mrcps xcs mux6 --problems 2000 --json`` (the whole-problem kernel ``run_mux``;
  mux11, mux20 and mux37 run the very same specialisation, loaded from what mux6 cached);
* ``xcs-woods2``: ``mrcps xcs woods2 --problems 200 --json`` (the Python XCS loop with the
  compiled deletion and update helpers);
* ``run-clyde``: ``mrcps run examples/clyde.prs --init 00110 --steps 2 --matcher numba --quiet``;
* ``run-fleet``: the fleet workload of ``mrcps bench fleet`` (16,320 productions, so ``auto``
  picks numba) written to files and run as ``mrcps run workload.prs --feed workload.jsonl
  --repeat-feed --steps 2 --quiet``.

    python benchmarks/compile_time.py [PATH ...] [--repeats 1] [--json]

Every path gets its own fresh cache, so each first run compiles all that path needs.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numba
import numpy as np

from mrcps.bench import fleet_workload, write_workload
from mrcps.resources import example_path

#: Run in the child: record each numba compile (CPU seconds, exclusive of nested compiles), run
#: the command line, then write the records and every kernel's signatures to $COMPILE_TIME_OUT.
CHILD = r"""
import atexit, json, os, sys, time
import numba.core.event as ev
from numba.core.registry import CPUDispatcher

stack, records = [], []

class Timer(ev.Listener):
    def on_start(self, event):
        d = event.data["dispatcher"]
        stack.append([f"{d.py_func.__module__}.{d.py_func.__qualname__}", time.process_time(), 0.0, event.data["args"]])

    def on_end(self, event):
        name, t0, nested, args = stack.pop()
        spent = time.process_time() - t0
        if stack:
            stack[-1][2] += spent
        within = stack[-1][0] if stack else None
        records.append({"kernel": name, "within": within, "args": str(args), "cpu_s": round(spent - nested, 3)})

ev.register("numba:compile", Timer())

def dump():
    kernels = {}
    for name in ("mrcps._kernels", "mrcps.xcs._kernels", "mrcps.xcs._fast"):
        module = sys.modules.get(name)
        for attr, value in sorted(vars(module).items()) if module else ():
            if isinstance(value, CPUDispatcher) and value.signatures:
                kernels[f"{name}.{attr}"] = [str(s) for s in value.signatures]
    with open(os.environ["COMPILE_TIME_OUT"], "w") as f:
        json.dump({"compiles": records, "signatures": kernels}, f)

atexit.register(dump)
from mrcps.cli import main
sys.argv = ["mrcps", *sys.argv[1:]]
raise SystemExit(main(sys.argv[1:]))
"""

PATHS = ("xcs-mux6", "xcs-woods2", "run-clyde", "run-fleet")


def _argv(path: str, workdir: Path) -> list[str]:
    """The ``mrcps`` arguments of a path (files it needs are written to ``workdir``)."""
    if path == "xcs-mux6":
        return ["xcs", "mux6", "--problems", "2000", "--json"]
    if path == "xcs-woods2":
        return ["xcs", "woods2", "--problems", "200", "--json"]
    if path == "run-clyde":
        clyde = str(example_path("clyde.prs"))
        return ["run", clyde, "--init", "00110", "--steps", "2", "--matcher", "numba", "--quiet"]
    if path == "run-fleet":
        fleet = fleet_workload()
        prs, jsonl = write_workload(fleet.productions, fleet.feed, workdir)
        return ["run", str(prs), "--feed", str(jsonl), "--repeat-feed", "--steps", "2", "--quiet"]
    raise ValueError(f"unknown path {path!r}: expected one of {', '.join(PATHS)}")


def _child(argv: list[str], cache: Path, out: Path) -> dict[str, Any]:
    """Wall and CPU seconds of one child process, with what it compiled."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "COMPILE_TIME_OUT": str(out)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", CHILD, *argv], env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} failed ({done.returncode}): {done.stderr.strip()[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    report = json.loads(out.read_text(encoding="utf-8"))
    return {"wall_s": round(wall, 2), "cpu_s": round(cpu, 2), **report}


def measure(path: str, repeats: int = 1) -> dict[str, Any]:
    """The first (fresh cache) and cached runs of ``path``; with ``repeats`` > 1, medians."""
    firsts, cached = [], []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory(prefix="mrcps-compile-") as tmp:
            work = Path(tmp)
            argv = _argv(path, work)
            (work / "cache").mkdir()
            firsts.append(_child(argv, work / "cache", work / "first.json"))
            cached.append(_child(argv, work / "cache", work / "cached.json"))
    first = firsts[-1]
    by_kernel: dict[str, float] = {}
    for record in first["compiles"]:
        by_kernel[record["kernel"]] = round(by_kernel.get(record["kernel"], 0.0) + record["cpu_s"], 3)
    return {
        "path": path,
        "argv": ["mrcps", *argv],
        "first_wall_s": float(np.median([r["wall_s"] for r in firsts])),
        "first_cpu_s": float(np.median([r["cpu_s"] for r in firsts])),
        "cached_wall_s": float(np.median([r["wall_s"] for r in cached])),
        "cached_cpu_s": float(np.median([r["cpu_s"] for r in cached])),
        "compiled_in_cached_run": len(cached[-1]["compiles"]),
        "compile_cpu_s_by_kernel": dict(sorted(by_kernel.items(), key=lambda kv: -kv[1])),
        "signatures": first["signatures"],
        "compiles": first["compiles"],
    }


def versions() -> dict[str, str]:
    """The versions the figures ran with."""
    return {"python": platform.python_version(), "numpy": np.__version__, "numba": numba.__version__}


def _print_human(result: dict[str, Any]) -> None:
    print(
        f"{result['path']}: first run {result['first_cpu_s']:.1f} s CPU ({result['first_wall_s']:.1f} s wall), "
        f"cached {result['cached_cpu_s']:.1f} s CPU ({result['cached_wall_s']:.1f} s wall)   "
        f"[{' '.join(result['argv'])}]"
    )
    for kernel, seconds in result["compile_cpu_s_by_kernel"].items():
        sigs = result["signatures"].get(kernel)  # (numba's own overloads are not listed)
        count = "" if sigs is None else f"  ({len(sigs)} signature{'s' if len(sigs) != 1 else ''})"
        print(f"    {seconds:7.2f} s  {kernel}{count}")
    if result["compiled_in_cached_run"]:
        print(f"    the cached run still compiled {result['compiled_in_cached_run']} kernel(s)")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="*", metavar="PATH", help=f"default: all of {', '.join(PATHS)}")
    parser.add_argument("--repeats", type=int, default=1, help="runs of each (medians reported)")
    parser.add_argument("--json", action="store_true", help="one JSON object per path")
    args = parser.parse_args()
    unknown = sorted(set(args.paths) - set(PATHS))
    if unknown:
        parser.error(f"unknown path {unknown[0]!r}: expected one of {', '.join(PATHS)}")
    print(json.dumps(versions()) if args.json else "versions: " + ", ".join(f"{k} {v}" for k, v in versions().items()))
    for path in args.paths or PATHS:
        result = measure(path, args.repeats)
        if args.json:
            print(json.dumps(result), flush=True)
        else:
            _print_human(result)
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

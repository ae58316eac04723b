"""What ``--trace`` and ``--mcap`` add to a step at scale (the scale workload, ``mrcps.sim.scale``).

    python benchmarks/trace_overhead.py [--robots 64 256 1024] [--steps 20]

Per robot count, one JSON line of milliseconds per step (mean over the steps, in one
interleaved run so that the parts are measured under the same load): ``step`` (the simulation
and production step), ``step_line`` (building the trace line), ``write`` (``json.dumps`` and
writing it), ``mcap`` (the MCAP messages of the line, compressed), and the bytes per step.
"""

from __future__ import annotations

import argparse
import gc
import json
import tempfile
import time
from pathlib import Path

from mrcps.sim.mcap_export import McapExport
from mrcps.sim.scale import scale_scenario_text
from mrcps.sim.scenario import load_scenario
from mrcps.sim.simulation import Simulation
from mrcps.sim.timing import rate_of
from mrcps.sim.tracefile import header, step_line


def measure(robots: int, steps: int, out: Path) -> dict[str, float | None]:
    path = out / f"scale-{robots}.toml"
    path.write_text(scale_scenario_text(robots, steps=steps))
    sim = Simulation(load_scenario(str(path)))
    gc.freeze()  # as mrcps sim does
    spent = dict.fromkeys(("step", "step_line", "write", "mcap"), 0.0)
    trace = out / f"t{robots}.jsonl"
    with trace.open("w") as f, McapExport(out / f"t{robots}.mcap", header(sim, steps)) as mcap:
        run = sim.run(steps)
        while True:
            t0 = time.perf_counter()
            record = next(run, None)
            if record is None:
                break
            t1 = time.perf_counter()
            line = step_line(sim, record)
            t2 = time.perf_counter()
            f.write(json.dumps(line) + "\n")
            t3 = time.perf_counter()
            mcap.add(line)
            t4 = time.perf_counter()
            for k, dt in zip(spent, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), strict=True):
                spent[k] += dt
    n = steps + 1
    result: dict[str, float | None] = {"robots": robots, "occupants": len(sim.occupants)}
    for k, v in spent.items():  # null when the n steps spent too little time in it to measure
        per = rate_of(n, v).seconds_per_unit
        result[f"{k}_ms"] = None if per is None else round(1e3 * per, 1)
    result["trace_MB_per_step"] = round(trace.stat().st_size / n / 1e6, 3)
    result["mcap_MB_per_step"] = round((out / f"t{robots}.mcap").stat().st_size / n / 1e6, 3)
    gc.unfreeze()
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, nargs="+", default=[64, 256, 1024])
    parser.add_argument("--steps", type=int, default=20)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as d:
        for r in args.robots:
            print(json.dumps(measure(r, args.steps, Path(d))), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Distributed runtime benchmark: steps/s with 16 to 1,024 robot processors over Zenoh (loopback).

Each size runs the ``fleet-nolock`` world with that many robots (Clyde program, locks off):
once in-process, once with the supervisor in this process and the robots in worker processes
(each a contiguous id range, as ``mrcps robot --id A-B`` hosts them: one Zenoh session and one
compiled set per worker). Prints one line per size and worker count (or JSON with ``--json``);
see README.md beside this file.

    python benchmarks/distributed.py [--steps 100] [--sizes 16,64,256,1024] [--workers 1,2,4] [--repeat 1] [--json]

Besides steps/s it reports the bytes the supervisor's session put and received per step (frame
payloads, signed envelopes included) and the per-step latency percentiles (p50, p99).
"""

from __future__ import annotations

import argparse
import gc
import io
import json
import math
import os
import re
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mrcps.sim.timing import measure_rate, rate_of, ratio

ROOT = Path(__file__).resolve().parents[1]
WARM_UP = 10
"""Steps run before the clock starts (kernels compile on first use, in every process)."""


WORLD = "fleet"
"""``fleet``: :func:`scenario_file`; ``scale``: the scale workload's world (the Clyde program alone,
``mrcps.sim.scale``), whose in-process steps are cheaper."""


def scenario_file(robots: int, directory: Path) -> Path:
    """``fleet-nolock`` with ``robots`` robots at its own density (4 robots in a 100 × 100 arena of
    4 × 4 quadrants with 6 humans, 6 ducks, 8 rats and an elephant), capacity 16 per robot."""
    if WORLD == "scale":
        from mrcps.sim.scale import scale_scenario_text

        path = directory / f"scale{robots}.toml"
        path.write_text(scale_scenario_text(robots))
        return path
    scale = math.sqrt(robots / 4)
    side = max(1, round(4 * scale))
    text = (ROOT / "examples" / "scenarios" / "fleet-nolock.toml").read_text()
    text = text.replace("count = 4", f"count = {robots}").replace("grid = [4, 4]", f"grid = [{side}, {side}]")
    world = (
        f"width = {100 * scale}\nheight = {100 * scale}\nhumans = {round(1.5 * robots)}\n"
        f"ducks = {round(1.5 * robots)}\nrats = {2 * robots}\nelephants = {max(1, robots // 4)}\n"
    )
    text = text.replace("[world]\n", "[world]\n" + world)
    text = text.replace('"../', f'"{ROOT / "examples"}/').replace("capacity = 64", f"capacity = {16 * robots}")
    path = directory / f"fleet{robots}.toml"
    path.write_text(text)
    return path


def worker(ids: list[int], endpoint: str, system: str) -> None:
    from mrcps.runtime.protocol import Keys
    from mrcps.runtime.worker import Worker
    from mrcps.runtime.zenoh_transport import ZenohTransport

    t = ZenohTransport(["tcp/127.0.0.1:0"], [endpoint])  # one session for all the worker's robots
    w = Worker(t, Keys(system), ids, log=io.StringIO())
    w.start(120)
    gc.freeze()  # as `mrcps robot` does once its robots joined (this process does nothing else)
    cpu = time.process_time()
    profile = os.environ.get("MRCPS_PROFILE_WORKER")
    if profile:
        import cProfile

        profiler = cProfile.Profile()
        profiler.enable()
    warm = False
    while not w.ended:
        time.sleep(0.01)
        if not warm and min(p.steps for p in w.procs.values()) >= WARM_UP:
            warm, cpu = True, time.process_time()  # the kernels compiled, the clock starts
    if profile:
        profiler.disable()
        profiler.dump_stats(f"{profile}-worker-{ids[0]}.prof")
    print(time.process_time() - cpu)  # CPU seconds spent answering lists
    t.close()


class CountingTransport:
    """The supervisor's transport, counting the payload bytes it puts and receives."""

    def __init__(self, inner: object) -> None:
        self.inner, self.out, self.got = inner, 0, 0

    def put(self, key: str, payload: bytes) -> None:
        self.out += len(payload)
        self.inner.put(key, payload)  # type: ignore[attr-defined]

    def subscribe(self, key_expr: str, handler):  # type: ignore[no-untyped-def]
        def counted(key: str, payload: bytes) -> None:
            self.got += len(payload)
            handler(key, payload)

        return self.inner.subscribe(key_expr, counted)  # type: ignore[attr-defined]

    def __getattr__(self, name: str) -> object:
        return getattr(self.inner, name)


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def in_process(robots: int, steps: int) -> tuple[float, dict[str, object]]:
    from mrcps.sim.scenario import load_scenario
    from mrcps.sim.simulation import Simulation

    with tempfile.TemporaryDirectory() as tmp:
        scenario = load_scenario(scenario_file(robots, Path(tmp)))
    for _ in Simulation(scenario, seed=0).run(WARM_UP):  # compiles the kernels (numba) first
        pass
    sim = Simulation(scenario, seed=0)
    run = sim.run(steps + WARM_UP)
    for _ in range(WARM_UP + 1):  # step 0 and the warm-up steps, as in the distributed run
        next(run)
    start = time.perf_counter()
    for _ in run:
        pass
    return rate_of(steps, time.perf_counter() - start).per_second, sim.metrics_json()


def in_process_cpu(robots: int, steps: int) -> float:
    """CPU milliseconds per in-process step (after the warm-up)."""
    from mrcps.sim.scenario import load_scenario
    from mrcps.sim.simulation import Simulation

    with tempfile.TemporaryDirectory() as tmp:
        scenario = load_scenario(scenario_file(robots, Path(tmp)))
    sim = Simulation(scenario, seed=0)
    run = sim.run(steps + WARM_UP)
    for _ in range(WARM_UP + 1):
        next(run)
    cpu = time.process_time()
    for _ in run:
        pass
    return (time.process_time() - cpu) / steps * 1000


def measure(robots: int, steps: int, workers: int = 2, profile: str | None = None) -> dict[str, object]:
    from mrcps.runtime.protocol import Keys
    from mrcps.runtime.supervisor import Supervisor
    from mrcps.runtime.zenoh_transport import ZenohTransport
    from mrcps.sim.scenario import load_scenario

    with tempfile.TemporaryDirectory() as tmp:
        scenario = load_scenario(scenario_file(robots, Path(tmp)))
        in_rate, in_metrics = in_process(robots, steps)
        in_cpu = in_process_cpu(robots, steps)
        port = free_port()
        endpoint = f"tcp/127.0.0.1:{port}"
        system = f"bench{robots}"
        transport = ZenohTransport([endpoint])
        counting = CountingTransport(transport)
        sup = Supervisor(scenario, counting, Keys(system), seed=0, step_timeout=10.0, log=io.StringIO())  # type: ignore[arg-type]
        size = -(-robots // workers)
        chunks = [list(range(1 + w * size, min(robots, (w + 1) * size) + 1)) for w in range(workers)]
        procs = [
            subprocess.Popen(
                [sys.executable, __file__, "--worker", ",".join(map(str, c)), endpoint, system], stdout=subprocess.PIPE
            )
            for c in chunks
            if c
        ]
        try:
            sup.wait_for_robots(120)
            run = sup.run(steps + WARM_UP)
            for _ in range(WARM_UP + 1):
                next(run)
            counting.out = counting.got = 0
            profiler = None
            if profile:
                import cProfile

                profiler = cProfile.Profile()
                profiler.enable()
            start = last = time.perf_counter()
            cpu, main_cpu = time.process_time(), time.thread_time()
            latencies = []
            for _ in run:
                now = time.perf_counter()
                latencies.append(now - last)
                last = now
            distributed = rate_of(steps, time.perf_counter() - start).per_second
            cpu, main_cpu = time.process_time() - cpu, time.thread_time() - main_cpu
            if profiler is not None:
                profiler.disable()
                profiler.dump_stats(f"{profile}-{robots}-{workers}.prof")
            out_bytes, in_bytes = counting.out, counting.got
        finally:
            for p in procs:
                p.wait(timeout=60)
            transport.close()
        # the workers' CPU time after the warm-up, all of them (they print it as they exit)
        workers_cpu = sum(float(p.stdout.read() or 0) for p in procs if p.stdout is not None)
        same = sup.sim.metrics_json() == in_metrics
    return {
        "robots": robots,
        "steps": steps,
        "in_process_steps_per_s": None if in_rate is None else round(in_rate, 1),
        "in_process_cpu_ms_per_step": round(in_cpu, 2),
        "distributed_steps_per_s": None if distributed is None else round(distributed, 1),
        "distributed_over_in_process": ratio(distributed, in_rate),
        "worker_processes": len(procs),
        "bytes_out_per_step": round(out_bytes / steps),
        "bytes_in_per_step": round(in_bytes / steps),
        "supervisor_cpu_ms_per_step": round(cpu / steps * 1000, 2),
        "supervisor_main_thread_cpu_ms_per_step": round(main_cpu / steps * 1000, 2),
        "workers_cpu_ms_per_step": round(workers_cpu / steps * 1000, 2),
        "p50_ms": round(percentile(latencies, 0.5) * 1000, 2),
        "p99_ms": round(percentile(latencies, 0.99) * 1000, 2),
        "same_metrics": same,
        "absences": [list(a) for a in sup.absent_log[:3]],
    }


def cli_path(robots: int, steps: int, workers: int) -> dict[str, object]:
    """The path a user runs: ``mrcps supervisor FILE --listen ... --steps N`` and ``workers`` ×
    ``mrcps robot --id A-B --connect ...`` as processes, against ``mrcps sim FILE --steps N``.

    The supervisor's rate is the one it prints itself past the first steps (the robots' kernels
    compile on their first lists); ``mrcps sim``'s is its wall clock less that of the same command
    for those first steps alone (start-up and compilation)."""
    cli = [sys.executable, "-m", "mrcps.cli"]
    with tempfile.TemporaryDirectory() as tmp:
        path = scenario_file(robots, Path(tmp))
        n = steps + WARM_UP

        sim_out: list[str] = []

        def sim_wall(k: int) -> float:
            t0 = time.perf_counter()
            command = [*cli, "sim", str(path), "--steps", str(k), "--json"]
            done = subprocess.run(command, check=True, capture_output=True)
            sim_out.append(done.stdout.decode().splitlines()[-1])
            return time.perf_counter() - t0

        startup = min(sim_wall(WARM_UP) for _ in range(2))  # start-up and the first steps, as the supervisor's rate
        # more steps while the difference is too short to measure; the metrics are the first run's (n steps)
        in_rate = measure_rate(lambda k: sim_wall(k + WARM_UP) - startup, steps, min_seconds=0.05).per_second
        in_metrics = json.loads(sim_out[2])["metrics"]
        endpoint, system = f"tcp/127.0.0.1:{free_port()}", f"cli{robots}"
        options = ["--listen", endpoint, "--steps", str(n), "--system", system, "--json", "--step-timeout", "10"]
        sup = subprocess.Popen(
            [*cli, "supervisor", str(path), *options, "--join-timeout", "300"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # the robots connect once it listens
            with socket.socket() as probe:
                if probe.connect_ex(("127.0.0.1", int(endpoint.rsplit(":", 1)[1]))) == 0:
                    break
            time.sleep(0.05)
        size = -(-robots // workers)
        ranges = [(1 + w * size, min(robots, (w + 1) * size)) for w in range(workers)]
        procs = [
            subprocess.Popen(
                [*cli, "robot", "--id", f"{a}-{b}", "--connect", endpoint, "--system", system],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
            for a, b in ranges
            if a <= b
        ]
        try:
            out, err = sup.communicate(timeout=900)
        finally:
            for p in procs:
                p.wait(timeout=60)
    found = re.search(r"; ([0-9.]+) steps/s after the first", err)
    if sup.returncode != 0 or found is None:
        raise SystemExit(f"mrcps supervisor failed: {err[-2000:]}")
    rate = float(found.group(1))
    metrics = json.loads(out.splitlines()[-1])["metrics"]
    absent = metrics.pop("absent")
    for extra in ("refused_frames", "dropped_events"):  # the supervisor's own counts
        metrics.pop(extra, None)
    return {
        "robots": robots,
        "steps": steps,
        "path": "cli",
        "worker_processes": len(procs),
        "in_process_steps_per_s": None if in_rate is None else round(in_rate, 1),
        "distributed_steps_per_s": round(rate, 1),
        "distributed_over_in_process": ratio(rate, in_rate),
        "same_metrics": metrics == in_metrics,
        "absences": absent[:3],
    }


def combined(runs: list[dict[str, object]]) -> dict[str, object]:
    """One line for repeated runs: the median of each figure (the ratio is each run's own, the
    in-process run measured just before its distributed run, so a machine whose speed drifts
    compares like with like), the ratios' range, all metrics equal, every absence."""
    if len(runs) == 1:
        return runs[0]
    out: dict[str, object] = {}
    for key, value in runs[0].items():
        if isinstance(value, int | float | None) and not isinstance(value, bool):
            # a figure unmeasurable (None) in some run: the median of those measured, None if none was
            measured = [float(r[key]) for r in runs if r[key] is not None]  # type: ignore[arg-type]
            out[key] = statistics.median(measured) if measured else None
        else:
            out[key] = value
    ratios = [float(r["distributed_over_in_process"]) for r in runs if r["distributed_over_in_process"] is not None]  # type: ignore[arg-type]
    out["repeats"] = len(runs)
    out["distributed_over_in_process_range"] = [min(ratios), max(ratios)] if ratios else None
    out["distributed_steps_per_s_runs"] = [r["distributed_steps_per_s"] for r in runs]
    out["same_metrics"] = all(r["same_metrics"] for r in runs)
    out["absences"] = [a for r in runs for a in r["absences"]][:3]  # type: ignore[attr-defined]
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--sizes", default="16,64,256,1024")
    parser.add_argument("--workers", default="1,2,4", help="worker process counts, comma-separated")
    parser.add_argument(
        "--repeat", type=int, default=1, help="runs per size and worker count, in-process then distributed (medians)"
    )
    parser.add_argument(
        "--cli", action="store_true", help="run `mrcps supervisor` and `mrcps robot` processes against `mrcps sim`"
    )
    parser.add_argument("--profile", metavar="PREFIX", help="cProfile the supervisor's steps into PREFIX-R-W.prof")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--world", choices=("fleet", "scale"), default="fleet", help="the world (default fleet)")
    parser.add_argument("--worker", nargs=3, metavar=("IDS", "ENDPOINT", "SYSTEM"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    global WORLD
    WORLD = args.world
    if args.worker:
        ids, endpoint, system = args.worker
        worker([int(x) for x in ids.split(",")], endpoint, system)
        return 0
    for size in (int(s) for s in args.sizes.split(",")):
        for workers in (int(w) for w in args.workers.split(",")):
            if args.cli:
                runs = [cli_path(size, args.steps, workers) for _ in range(args.repeat)]
            else:
                runs = [measure(size, args.steps, workers, args.profile) for _ in range(args.repeat)]
            result = {"world": args.world, **combined(runs)}
            print(json.dumps(result) if args.json else " ".join(f"{k}={v}" for k, v in result.items()), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

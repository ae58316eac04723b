"""Distributed runtime benchmark: steps/s with 4, 16 and 64 robot processors over Zenoh (loopback).

Each size runs the ``fleet-nolock`` world with that many robots (Clyde program, locks off):
once in-process, once with the supervisor in this process and the robot processors as
separate Zenoh sessions spread over two worker processes. Prints one line per size (or JSON
with ``--json``); see README.md beside this file.

    python benchmarks/distributed.py [--steps 100] [--sizes 4,16,64] [--workers 2] [--json]

Besides steps/s it reports the bytes the supervisor's session put and received per step (frame
payloads, signed envelopes included) and the per-step latency percentiles (p50, p99).
"""

from __future__ import annotations

import argparse
import io
import json
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def scenario_file(robots: int, directory: Path) -> Path:
    grid = 4 if robots <= 16 else 8
    text = (ROOT / "examples" / "scenarios" / "fleet-nolock.toml").read_text()
    text = text.replace("count = 4", f"count = {robots}").replace("grid = [4, 4]", f"grid = [{grid}, {grid}]")
    text = text.replace('"../', f'"{ROOT / "examples"}/').replace("capacity = 64", f"capacity = {16 * robots}")
    path = directory / f"fleet{robots}.toml"
    path.write_text(text)
    return path


def worker(ids: list[int], endpoint: str, system: str) -> None:
    from mrcps.runtime.processor import RobotProcessor
    from mrcps.runtime.protocol import Keys
    from mrcps.runtime.zenoh_transport import ZenohTransport

    t = ZenohTransport(["tcp/127.0.0.1:0"], [endpoint])  # one session for all the worker's robots
    procs = [RobotProcessor(t, Keys(system), k, log=io.StringIO()) for k in ids]
    for p in procs:
        p.start(60)
    while not all(p.ended.is_set() for p in procs):
        time.sleep(0.05)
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


def measure(robots: int, steps: int, workers: int = 2) -> dict[str, object]:
    from mrcps.runtime.protocol import Keys
    from mrcps.runtime.supervisor import Supervisor
    from mrcps.runtime.zenoh_transport import ZenohTransport
    from mrcps.sim.scenario import load_scenario
    from mrcps.sim.simulation import Simulation

    with tempfile.TemporaryDirectory() as tmp:
        scenario = load_scenario(scenario_file(robots, Path(tmp)))
        sim = Simulation(scenario, seed=0)
        start = time.perf_counter()
        for _ in sim.run(steps):
            pass
        in_process = steps / (time.perf_counter() - start)
        port = free_port()
        endpoint = f"tcp/127.0.0.1:{port}"
        system = f"bench{robots}"
        transport = ZenohTransport([endpoint])
        counting = CountingTransport(transport)
        sup = Supervisor(scenario, counting, Keys(system), seed=0, step_timeout=10.0, log=io.StringIO())  # type: ignore[arg-type]
        chunks = [list(range(1 + w, robots + 1, workers)) for w in range(workers)]
        procs = [
            subprocess.Popen([sys.executable, __file__, "--worker", ",".join(map(str, c)), endpoint, system])
            for c in chunks
            if c
        ]
        try:
            sup.wait_for_robots(120)
            run = sup.run(steps)
            next(run)
            counting.out = counting.got = 0
            start = last = time.perf_counter()
            latencies = []
            for _ in run:
                now = time.perf_counter()
                latencies.append(now - last)
                last = now
            distributed = steps / (time.perf_counter() - start)
            out_bytes, in_bytes = counting.out, counting.got
        finally:
            for p in procs:
                p.wait(timeout=60)
            transport.close()
        same = sup.sim.metrics_json() == sim.metrics_json()
    return {
        "robots": robots,
        "steps": steps,
        "in_process_steps_per_s": round(in_process, 1),
        "distributed_steps_per_s": round(distributed, 1),
        "worker_processes": len(procs),
        "bytes_out_per_step": round(out_bytes / steps),
        "bytes_in_per_step": round(in_bytes / steps),
        "p50_ms": round(percentile(latencies, 0.5) * 1000, 2),
        "p99_ms": round(percentile(latencies, 0.99) * 1000, 2),
        "same_metrics": same,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--sizes", default="4,16,64")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--worker", nargs=3, metavar=("IDS", "ENDPOINT", "SYSTEM"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        ids, endpoint, system = args.worker
        worker([int(x) for x in ids.split(",")], endpoint, system)
        return 0
    for size in (int(s) for s in args.sizes.split(",")):
        result = measure(size, args.steps, args.workers)
        print(json.dumps(result) if args.json else " ".join(f"{k}={v}" for k, v in result.items()), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

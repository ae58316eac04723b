"""``mrcps view``: serve the live web view of a scenario, a trace file or a running supervisor.

The page's URL is the first line on stdout; everything else goes to stderr. The server runs until
interrupted (Ctrl-C or SIGTERM).
"""

from __future__ import annotations

import argparse
import sys
import threading
from pathlib import Path
from typing import Any, TextIO

from mrcps.errors import ConfigError
from mrcps.files import open_regular
from mrcps.sim.scenario import BUILTIN, load_scenario
from mrcps.sim.simulation import Simulation

__all__ = ["add_parser", "run_view"]


def add_parser(sub: Any) -> None:
    """Add ``view`` to an ``argparse`` subparsers object."""
    p = sub.add_parser("view", help="serve a live web view of a scenario, a trace file or a running supervisor")
    p.add_argument(
        "target",
        nargs="?",
        metavar="SCENARIO|TRACE",
        help=f"a built-in scenario ({', '.join(BUILTIN)}), a scenario .toml file, or a --trace .jsonl file",
    )
    p.add_argument("--connect", metavar="ENDPOINT", help="watch a running supervisor, e.g. tcp/127.0.0.1:7447")
    p.add_argument("--system", default="*", help="with --connect: the system name (default: any)")
    p.add_argument(
        "--scenario", metavar="SCENARIO", help="with a trace or --connect: decode messages as this scenario's"
    )
    p.add_argument("--port", type=int, default=0, metavar="P", help="port on 127.0.0.1 (default: any free one)")
    p.add_argument("--steps", type=int, metavar="N", help="with a scenario: steps to run (default: the scenario's)")
    p.add_argument("--seed", type=int, metavar="S", help="with a scenario: seed (default: the scenario's)")
    p.add_argument(
        "--rate", type=float, metavar="R", help="with a scenario: at most R steps a second (default: no limit)"
    )


def _is_trace(target: str) -> bool:
    path = Path(target)
    named = path.suffix in (".jsonl", ".json")
    if named and not path.exists():
        raise ConfigError(f"trace {target}: no such file")
    if target in BUILTIN or path.suffix == ".toml" or not (named or path.is_file()):
        return False
    with open_regular(path, "trace") as f:  # a FIFO or a device is refused, not read
        return f.read(64).lstrip().startswith(b"{")


def _log(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def run_view(args: argparse.Namespace, out: TextIO) -> int:
    """Run ``mrcps view``."""
    try:
        from mrcps.view.server import serve
    except ImportError as exc:  # aiohttp missing
        raise ConfigError(f"mrcps view needs the view extra (pip install 'mrcps[view]'): {exc}") from None
    from mrcps.runtime.protocol import Keys
    from mrcps.view.frames import header_of
    from mrcps.view.sources import FrameStore, ListSubscriber, read_trace, simulate

    if not 0 <= args.port <= 65535:
        raise ConfigError(f"--port must be in 0..65535, got {args.port}")
    if (args.target is None) == (args.connect is None):
        raise ConfigError("view: give a SCENARIO or a TRACE, or --connect ENDPOINT (one of them)")
    if args.rate is not None and not args.rate > 0:
        raise ConfigError(f"--rate must be > 0, got {args.rate}")
    if args.steps is not None and args.steps < 0:
        raise ConfigError(f"--steps must be >= 0, got {args.steps}")
    stop = threading.Event()
    closers: list[Any] = []
    if args.connect is not None or _is_trace(args.target):
        # a scenario only decodes what is shown (a versioned trace's header holds the arena already)
        sim = Simulation(load_scenario(args.scenario)) if args.scenario else None
        store = FrameStore(header_of(sim, "zenoh" if args.connect else "trace"))
        if args.connect is not None:
            if not args.connect.startswith("tcp/127.0.0.1:"):
                raise ConfigError(f"--connect {args.connect!r}: only loopback endpoints tcp/127.0.0.1:PORT")
            if args.system != "*":
                Keys(args.system)  # one key chunk, or a one-line error
            closers.append(ListSubscriber(args.connect, args.system, store, sim, _log))
        else:
            read_trace(Path(args.target), store, sim)
    else:
        sim = Simulation(load_scenario(args.target), seed=args.seed)
        steps = sim.scenario.steps if args.steps is None else args.steps
        store = FrameStore(header_of(sim, "simulation", steps))
        thread = threading.Thread(target=simulate, args=(sim, steps, store, stop, args.rate), daemon=True)
        thread.start()

    def ready(url: str) -> None:
        out.write(url + "\n")
        out.flush()
        _log(f"mrcps view: serving {url} (Ctrl-C stops)")

    try:
        serve(store, args.port, ready)
    finally:
        stop.set()
        for c in closers:
            c.close()
    return 0

"""``mrcps supervisor`` and ``mrcps robot``: the distributed runtime from the command line."""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import time
from collections.abc import Callable
from contextlib import ExitStack
from pathlib import Path
from typing import Any, TextIO

from mrcps.cli_support import open_output
from mrcps.errors import ConfigError
from mrcps.files import read_text
from mrcps.limits import MAX_SMALL_FILE_BYTES
from mrcps.runtime.protocol import Keys, robot_ids
from mrcps.runtime.users import access_rules, check_users, read_users
from mrcps.sim.scenario import BUILTIN, load_scenario
from mrcps.system import settled_heap

__all__ = ["add_parsers", "run_robot", "run_supervisor"]


def _seconds(text: str) -> float:
    """An argument type: a finite positive number of seconds (every timeout of the runtime)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not math.isfinite(value) or value <= 0 or value > 86400:
        raise argparse.ArgumentTypeError(f"expected a finite positive number of seconds (at most 86400), got {text!r}")
    return value


def _count(least: int) -> Callable[[str], int]:
    """An argument type: a whole number of steps, at least ``least``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number of steps, got {text!r}") from None
        if value < least:
            raise argparse.ArgumentTypeError(f"expected a number of steps >= {least}, got {text!r}")
        return value

    return parse


_steps = _count(1)


def _ids(text: str) -> list[int]:
    """An argument type: robot ids (:func:`mrcps.runtime.protocol.robot_ids`)."""
    try:
        return robot_ids(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_parsers(sub: Any) -> None:
    """Add ``supervisor`` and ``robot`` to an ``argparse`` subparsers object."""
    s = sub.add_parser("supervisor", help="run a scenario's world and message list for remote robot processors")
    s.add_argument("scenario", help=f"a built-in scenario ({', '.join(BUILTIN)}) or a scenario .toml file")
    s.add_argument(
        "--listen",
        action="append",
        required=True,
        metavar="ENDPOINT",
        help="Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable)",
    )
    s.add_argument("--system", default="default", help="system name: keys live under mrcps/<system>/")
    s.add_argument("--steps", type=_count(0), metavar="N", help="steps to run, >= 0 (default: the scenario's)")
    s.add_argument("--seed", type=int, metavar="S")
    s.add_argument(
        "--step-timeout",
        type=_seconds,
        default=2.0,
        metavar="S",
        help="seconds to wait for the posts of one step (default 2)",
    )
    s.add_argument("--join-timeout", type=_seconds, default=30.0, metavar="S", help="wait for the robots (default 30)")
    s.add_argument("--json", action="store_true", help="the same --json lines as mrcps sim")
    s.add_argument(
        "--trace",
        metavar="OUT.jsonl",
        help="write each step's trace line (checked before the run); with --resume, the first run's trace "
        "is continued: the lines after the checkpoint's step are cut, and the resumed run's follow",
    )
    s.add_argument(
        "--checkpoint",
        metavar="PATH",
        help="write a checkpoint after every step, signed with a key derived from --key (without --key: "
        "with PATH.key, created mode 0600 beside it)",
    )
    s.add_argument(
        "--resume", metavar="PATH", help="continue from a checkpoint (verified with --key, else with PATH.key)"
    )
    s.add_argument(
        "--replay-absences",
        metavar="TRACE.jsonl",
        help="make the robots a trace lists as absent absent again at the same steps, with the same "
        "reasons (with --resume: the resumed run reproduces the recorded one)",
    )
    s.add_argument(
        "--checkpoint-every",
        type=_steps,
        default=1,
        metavar="N",
        help="write the checkpoint every N steps (default 1: every step)",
    )
    s.add_argument(
        "--users",
        metavar="FILE",
        help="user:password lines (Zenoh's dictionary file, read in place, never copied); switches on "
        "authentication and access control (user robot<k> publishes only robot k's keys, every other user "
        "only reads)",
    )
    s.add_argument(
        "--key",
        metavar="FILE",
        help="the supervisor's long-term key (created, mode 0600, with FILE.pub beside it, when missing); "
        "robots pin FILE.pub with --supervisor-key",
    )
    r = sub.add_parser("robot", help="run robot processors (one or many over one Zenoh session)")
    r.add_argument(
        "--id",
        type=_ids,
        required=True,
        metavar="K",
        help="the robot's index, or several: 1-64, 1,3,5-8 (one process, one Zenoh session)",
    )
    r.add_argument("--connect", action="append", required=True, metavar="ENDPOINT", help="the supervisor's endpoint")
    r.add_argument("--listen", action="append", metavar="ENDPOINT", help="default tcp/127.0.0.1:0")
    r.add_argument("--system", default="default")
    r.add_argument("--program", metavar="FILE", help="a robot-relative program instead of the scenario's")
    r.add_argument("--join-timeout", type=_seconds, default=30.0, metavar="S")
    r.add_argument(
        "--rejoin-timeout",
        type=_seconds,
        default=30.0,
        metavar="S",
        help="when the supervisor is gone, how long to try joining a new (--resume'd) one (default 30)",
    )
    r.add_argument("--user", metavar="NAME", help="Zenoh user (with --password-file)")
    r.add_argument("--password-file", metavar="FILE")
    r.add_argument(
        "--supervisor-key",
        metavar="FILE",
        help="the supervisor's public key (the FILE.pub its --key wrote): join no other supervisor",
    )


_acl = access_rules  # the name the tests import


def run_supervisor(args: argparse.Namespace, out: TextIO) -> int:
    """Run ``mrcps supervisor``."""
    from mrcps.runtime.session import KeyPair
    from mrcps.runtime.supervisor import Supervisor
    from mrcps.runtime.zenoh_transport import ZenohAuth, ZenohTransport

    scenario = load_scenario(args.scenario)
    keys = Keys(args.system)
    auth = None
    if args.users:
        users = read_users(args.users)
        check_users(users, len(scenario.system.robots), args.users)
        auth = ZenohAuth(dictionary=users, acl=access_rules(keys, users), dictionary_file=Path(args.users))
    with ExitStack() as stack:
        # the output is checked (and opened) before anything runs: a bad path is one line, exit 2
        trace = stack.enter_context(_open_trace(args.trace, bool(args.resume))) if args.trace else None
        transport = ZenohTransport(args.listen, (), auth)
        stack.callback(transport.close)
        sup = Supervisor(
            scenario,
            transport,
            keys,
            seed=args.seed,
            step_timeout=args.step_timeout,
            checkpoint=args.checkpoint,
            resume=args.resume,
            key=KeyPair.load_or_create(Path(args.key)) if args.key else None,
            checkpoint_every=args.checkpoint_every,
            replay=args.replay_absences,
            trace=trace,
        )
        stack.callback(sup.close)
        if trace is not None and args.resume:
            _continue_trace(Path(args.trace), sup)
        steps = scenario.steps if args.steps is None else args.steps
        print(
            f"supervisor of system {keys.system!r} ({scenario.name}) listening on {', '.join(args.listen)}; "
            f"waiting for {sup.n} robots",
            file=sys.stderr,
            flush=True,
        )
        sup.wait_for_robots(args.join_timeout)
        if trace is not None and not args.resume:  # the header line, as mrcps sim --trace writes it
            trace.write(json.dumps(sup.sim.trace_header(steps)) + "\n")
        start, warm, done = time.perf_counter(), None, 0
        for _ in sup.run(steps):
            done += 1
            if done == WARM_STEPS:  # the robots' kernels compile on their first lists
                warm = time.perf_counter()
        _say_rate(done, start, warm)
        metrics = sup.sim.metrics_json()
        metrics["absent"] = [{"step": s, "robot": k, "reason": why} for s, k, why in sup.absent_log]
        metrics["refused_frames"] = sup.refused_frames
        metrics["dropped_events"] = sup.dropped_events
        result = {"scenario": scenario.name, "steps": steps, "seed": sup.sim.seed, "metrics": metrics}
        out.write((json.dumps(result) if args.json else _summary(result)) + "\n")
    return 0


def _open_trace(path: str, resume: bool) -> TextIO:
    """``--trace``, opened for writing; with ``--resume``, for appending (the first run's trace is
    continued, never truncated: :func:`_continue_trace`).

    Raises:
        ConfigError: it cannot be written.
    """
    if not resume:
        return open_output(path, "--trace")
    try:
        return Path(path).open("a", encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"--trace: cannot write {path}: {exc.strerror}") from None


def _continue_trace(path: Path, sup: Any) -> None:
    """With ``--resume``: cut the first run's trace at ``path`` after the checkpoint's step
    (:func:`mrcps.runtime.checkpoint.continue_trace`), saying so on stderr."""
    from mrcps.runtime.checkpoint import continue_trace

    if path.exists() and path.stat().st_size:
        cut = continue_trace(path, sup.step, sup.sim)
        print(
            f"--trace {path}: continuing the first run's trace after step {sup.step} "
            f"({cut} line{'s' * (cut != 1)} past the checkpoint cut: the resumed run writes them again)",
            file=sys.stderr,
            flush=True,
        )


WARM_STEPS = 10
"""Steps after which the supervisor's rate line counts again (kernels compile on first use)."""


def _say_rate(done: int, start: float, warm: float | None) -> None:
    """One line on stderr: how many steps ran in how long (and, past the first steps, how fast)."""
    now = time.perf_counter()
    line = f"ran {done} steps in {now - start:.2f} s ({done / max(now - start, 1e-9):.1f} steps/s"
    if warm is not None and done > WARM_STEPS:
        line += f"; {(done - WARM_STEPS) / max(now - warm, 1e-9):.1f} steps/s after the first {WARM_STEPS}"
    print(line + ")", file=sys.stderr, flush=True)


def _summary(result: dict[str, Any]) -> str:
    m = result["metrics"]
    keys = ("rats_caught", "steps_near_elephant", "robot_collisions", "commands_refused", "refused_frames")
    parts = [f"{k}={m[k]}" for k in keys]
    return (
        f"scenario {result['scenario']}: {result['steps']} steps, seed {result['seed']}: "
        + " ".join(parts)
        + (f"; absent: {len(m['absent'])} events" if m["absent"] else "")
    )


def run_robot(args: argparse.Namespace, out: TextIO) -> int:
    """Run ``mrcps robot`` until the supervisor ends the run (or the process is stopped)."""
    from mrcps.runtime.session import read_public
    from mrcps.runtime.worker import Worker
    from mrcps.runtime.zenoh_transport import ZenohAuth, ZenohTransport, check_authenticated

    auth = None
    if args.user:
        if not args.password_file:
            raise ConfigError("--user needs --password-file")
        password = read_text(args.password_file, "password file", MAX_SMALL_FILE_BYTES, option="--password-file")
        password = password.strip()
        auth = ZenohAuth(user=args.user, password=password)
    transport = ZenohTransport(args.listen or ["tcp/127.0.0.1:0"], args.connect, auth)
    if auth is not None:
        try:
            check_authenticated(transport, args.connect, args.user, min(args.join_timeout, 5.0))
        except ConfigError:
            transport.close()
            raise
    stopping = {"flag": False, "running": False}

    def stop(signum: int, frame: Any) -> None:
        stopping["flag"] = True
        if not stopping["running"]:  # still reading its files or joining: end now, not after the join
            raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, stop)
    worker = None
    try:
        pinned = read_public(Path(args.supervisor_key)) if args.supervisor_key else None
        # one worker: its robots keep a session each, and are matched as one compiled set
        worker = Worker(
            transport,
            Keys(args.system),
            args.id,
            program=args.program,
            supervisor_key=pinned,
            rejoin_timeout=args.rejoin_timeout,
        )
        procs = list(worker.procs.values())
        worker.start(args.join_timeout)
        stopping["running"] = True
        with settled_heap():  # it only answers lists now: its compiled set need not be traversed again
            while not all(p.ended.is_set() for p in procs) and not stopping["flag"]:
                lost = [p.robot for p in procs if p.lost.is_set()]
                if lost:
                    raise ConfigError(
                        f"robot {', '.join(map(str, lost))}: the supervisor is gone and none answered "
                        f"within {args.rejoin_timeout:g} s"
                    )
                time.sleep(0.2)
        for proc in procs:
            print(f"robot {proc.robot}: run ended after {proc.steps} steps", file=sys.stderr, flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        if worker is not None:
            worker.close()  # nothing is answered on the session once it closes
        transport.close()
    return 0

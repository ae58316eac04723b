"""The ``mrcps`` command-line tool.

Subcommands: ``run`` (run a production system or a multi-robot system),
``sim`` (a simulated world scenario), ``check`` (static checks), ``tags`` (the tag layout of a multi-robot system),
``fmt`` (print a rule file in canonical form), ``expand`` (expand action
pass-through), ``bench`` (benchmarks). Results go to stdout; errors go to
stderr as one line, with exit status 2.
"""

from __future__ import annotations

import argparse
import gc
import json
import sys
from collections.abc import Callable, Sequence
from typing import TextIO

from mrcps import __version__
from mrcps.analysis.check import CheckReport, check_productions
from mrcps.analysis.passthrough import expand_rules
from mrcps.errors import ConfigError, MessageError, MrcpsError, WidthError
from mrcps.learning import cli as learning_cli
from mrcps.message_list import encode_messages
from mrcps.mrc.check import (
    CommandReader,
    Contradiction,
    command_reader,
    contradictory_productions,
    program_command_reader,
)
from mrcps.mrc.config import load_system
from mrcps.mrc.system import MRCSystem
from mrcps.mrc.tags import TagLayout
from mrcps.production import ProductionSet
from mrcps.rulefile import format_rules, load_rules, read_rule_text
from mrcps.runtime import cli as runtime_cli
from mrcps.selection import POLICIES
from mrcps.sim import cli as sim_cli
from mrcps.system import MATCHERS, ProductionSystem
from mrcps.trace import EndRecord, StepRecord
from mrcps.view import cli as view_cli
from mrcps.world import Feed, OutsideWorld, Silence
from mrcps.xcs import cli as xcs_cli

__all__ = ["build_parser", "main"]


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``mrcps``."""
    parser = argparse.ArgumentParser(prog="mrcps", description="Production systems for multi-robot control.")
    parser.add_argument("--version", action="version", version=f"mrcps {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser("run", help="run a production system and print its trace")
    run.add_argument("program", help="a .prs rule file, or a multi-robot system .toml file")
    run.add_argument("--init", action="append", default=[], metavar="MSG", help="an initial message (repeatable)")
    run.add_argument("--feed", metavar="FEED.jsonl", help='external messages: lines {"step": t, "messages": [...]}')
    run.add_argument("--repeat-feed", action="store_true", help="replay the feed from its start when it runs out")
    run.add_argument("--steps", type=_positive, default=1000, metavar="N", help="maximum steps (default 1000)")
    run.add_argument(
        "--capacity", type=_positive, metavar="M", help="list capacity m (default: file header, else none)"
    )
    run.add_argument("--policy", choices=POLICIES, help="selection policy when the list overflows")
    run.add_argument("--seed", type=int, metavar="S", help="seed for the strength and random policies")
    run.add_argument("--matcher", choices=MATCHERS, default="auto", help="matching engine (default auto)")
    run.add_argument("--internal-first", action="store_true", help="let external messages compete with internal ones")
    out = run.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="one JSON object per step, then an end line")
    run.add_argument("--quiet", action="store_true", help="print only the final line")
    del out

    check = sub.add_parser("check", help="static checks: duplicates, dead productions, cover, command conflicts")
    check.add_argument("program", help="a .prs rule file, or a multi-robot system .toml file")
    check.add_argument("--external", action="append", metavar="PATTERN", help="a possible external message pattern")
    check.add_argument(
        "--codebook",
        choices=("default", "full"),
        default="default",
        help="codebook for the command-conflict check of a robot-relative .prs program (default: default)",
    )
    check.add_argument("--json", action="store_true")

    tags = sub.add_parser("tags", help="print the message tag layout of a multi-robot system")
    tags.add_argument("--robots", type=_positive, required=True, metavar="R")
    tags.add_argument("--payload", type=_positive, required=True, metavar="K")
    tags.add_argument("--json", action="store_true")

    fmt = sub.add_parser("fmt", help="print a rule file in canonical form")
    fmt.add_argument("program")

    expand = sub.add_parser("expand", help="expand action pass-through ('*') into 2^k productions")
    expand.add_argument("program")

    sim_cli.add_parser(sub)
    runtime_cli.add_parsers(sub)
    learning_cli.add_parsers(sub)
    xcs_cli.add_parser(sub)
    view_cli.add_parser(sub)

    bench = sub.add_parser("bench", help="run the benchmarks and print their figures")
    bench.add_argument("workload", nargs="?", choices=("paper", "cover", "fleet", "scale", "all"), default="all")
    bench.add_argument("--seconds", type=float, default=2.0, help="time budget per measurement (default 2)")
    bench.add_argument("--no-clips", action="store_true", help="skip the CLIPS comparison")
    bench.add_argument("--json", action="store_true")
    return parser


def _format_step(r: StepRecord) -> str:
    text = f"step {r.step:>5}  list: {' '.join(r.messages) or '(empty)'}"
    if r.fired:
        text += f"  fired: {' '.join(r.fired)}"
    if r.external:
        text += f"  external: {' '.join(r.external)}"
    if r.dropped:
        text += f"  dropped: {' '.join(r.dropped)}"
    for robot in getattr(r, "robots", ()):
        parts = []
        if robot.commands:
            parts.append("commands " + ", ".join(robot.commands))
        parts += [f"refused {o.name} ({o.reason})" for o in robot.outcomes if not o.applied]
        parts += [f"conflict {' vs '.join(map(str, c.commands))}" for c in robot.conflicts]
        if parts:
            text += f"\n        {robot.name}: " + "; ".join(parts)
    return text


def _format_end(e: EndRecord) -> str:
    text = f"end: {e.end} at step {e.step}"
    if e.period is not None:
        text += f" (period {e.period}, cycle starts at step {e.cycle_start})"
    return text


def _make_system(args: argparse.Namespace) -> ProductionSystem | MRCSystem:
    if args.capacity == 0:
        raise ConfigError("--capacity must be >= 1")
    if args.program.endswith(".toml"):
        return load_system(
            args.program,
            capacity=args.capacity,
            policy=args.policy,
            seed=args.seed,
            external_first=False if args.internal_first else None,
        )
    return ProductionSystem(
        load_rules(args.program),
        capacity=args.capacity,
        policy=args.policy,
        seed=args.seed,
        external_first=not args.internal_first,
        matcher=args.matcher,
    )


def _cmd_run(args: argparse.Namespace, out: TextIO) -> int:
    if args.repeat_feed and not args.feed:
        raise ConfigError("--repeat-feed needs --feed")
    system = _make_system(args)
    gc.freeze()  # the compiled set is built: keep it out of the garbage collector's way while steps run
    width = system.width
    world: OutsideWorld = Feed.load(args.feed, width, repeat=args.repeat_feed) if args.feed else Silence()
    try:
        init = encode_messages(args.init, width)
    except (MessageError, WidthError) as exc:
        raise type(exc)(f"--init: {exc}") from None
    run = system.run(init, world, max_steps=args.steps)
    for record in run:
        if args.quiet:
            continue
        out.write((json.dumps(record.to_json()) if args.json else _format_step(record)) + "\n")
    end = run.end
    assert end is not None  # the run has finished
    out.write((json.dumps(end.to_json()) if args.json else _format_end(end)) + "\n")
    return 0


def _checked_sets(args: argparse.Namespace) -> list[tuple[str, ProductionSet, CommandReader]]:
    """(name, production set, action → command) for each set that ``check`` examines."""
    if args.program.endswith(".toml"):
        mrc = load_system(args.program)
        out = []
        for j, (spec, ps, book) in enumerate(zip(mrc.specs, mrc.sets, mrc.codebooks, strict=True), 1):
            seg, k = mrc.layout.segment(j, "control"), mrc.layout.payload
            out.append((spec.name, ps, command_reader(seg.pattern[: mrc.layout.tag_bits], book, k)))
        return out
    ps = load_rules(args.program)
    return [("", ps, program_command_reader(ps.width, args.codebook))]


def _cmd_check(args: argparse.Namespace, out: TextIO) -> int:
    results = []
    for name, ps, command_of in _checked_sets(args):
        report = check_productions(ps, args.external)
        contradictions = contradictory_productions(ps, command_of, args.external)
        results.append((name, ps, report, contradictions))
    if args.json:
        objs = []
        for name, _ps, report, contradictions in results:
            obj = report.to_json()
            obj["contradictory_commands"] = [c.to_json() for c in contradictions]
            objs.append({"robot": name, **obj} if name else obj)
        out.write(json.dumps(objs if args.program.endswith(".toml") else objs[0]) + "\n")
        return 0 if all(r.ok for _, _, r, _ in results) else 1
    for name, ps, report, contradictions in results:
        if name:
            out.write(f"== {name}\n")
        _print_report(ps, report, contradictions, out)
    return 0 if all(r.ok for _, _, r, _ in results) else 1


def _print_report(ps: ProductionSet, report: CheckReport, contradictions: list[Contradiction], out: TextIO) -> None:
    for group in report.duplicates:
        out.write(f"duplicate productions: {', '.join(group)}\n")
    for label, cond in report.never_fire:
        out.write(f"never fires: {label} (condition {cond} matches no action and no external message)\n")
    if not report.externals:
        out.write("note: no external messages declared (add 'external PATTERN' lines or --external)\n")
    if report.cover.covered:
        out.write("cover: every non-empty list satisfies some production\n")
    else:
        out.write(f"cover: not covered; no production fires on the list [{report.cover.witness}]\n")
    if report.uncovered_excluded:
        out.write(f"cover excludes (negated or contradictory conditions): {', '.join(report.uncovered_excluded)}\n")
    for c in contradictions:
        out.write(
            f"contradictory commands in one step: {c.first} ({c.first_command}) and {c.second} ({c.second_command})\n"
        )
    out.write(f"{len(ps)} productions, width {ps.width}: {'ok' if report.ok else 'problems found'}\n")


def _cmd_tags(args: argparse.Namespace, out: TextIO) -> int:
    layout = TagLayout(args.robots, args.payload)
    if args.json:
        out.write(json.dumps(layout.to_json()) + "\n")
        return 0
    out.write(
        f"{layout.robots} robots, primary tag {layout.primary_bits} bits, secondary tag 2 bits, "
        f"payload {layout.payload} bits: width {layout.width}\n"
    )
    for seg in layout.segments():
        out.write(
            f"{seg.name:<28} {seg.pattern}  mask {seg.mask:0{layout.width}b} value {seg.value:0{layout.width}b}\n"
        )
    return 0


def _cmd_expand(args: argparse.Namespace, out: TextIO) -> int:
    out.write(format_rules(expand_rules(read_rule_text(args.program), path=args.program)))
    return 0


def _cmd_bench(args: argparse.Namespace, out: TextIO) -> int:
    from mrcps.bench import run_benchmarks

    run_benchmarks(args.workload, seconds=args.seconds, clips=not args.no_clips, as_json=args.json, out=out)
    return 0


def _cmd_fmt(args: argparse.Namespace, out: TextIO) -> int:
    out.write(format_rules(load_rules(args.program)))
    return 0


#: subcommand -> handler(args, stdout) -> exit status
COMMANDS: dict[str, Callable[[argparse.Namespace, TextIO], int]] = {
    "run": _cmd_run,
    "check": _cmd_check,
    "fmt": _cmd_fmt,
    "expand": _cmd_expand,
    "tags": _cmd_tags,
    "bench": _cmd_bench,
    "sim": sim_cli.run_sim,
    "compare": sim_cli.run_compare,
    "replay": sim_cli.run_replay,
    "export": sim_cli.run_export,
    "supervisor": runtime_cli.run_supervisor,
    "robot": runtime_cli.run_robot,
    "learn": learning_cli.run_learn,
    "explain": learning_cli.run_explain,
    "xcs": xcs_cli.run,
    "view": view_cli.run_view,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``mrcps`` with ``argv`` (default: the process arguments); return the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    out = sys.stdout
    try:
        return COMMANDS[args.command](args, out)
    except MrcpsError as exc:
        print(f"mrcps: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    raise SystemExit(main())

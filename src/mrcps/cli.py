"""The ``mrcps`` command-line tool.

Subcommands: ``run`` (run a production system or a multi-robot system),
``sim`` (a simulated world scenario), ``check`` (static checks), ``tags`` (the tag layout of a multi-robot system),
``fmt`` (print a rule file in canonical form), ``expand`` (expand action
pass-through), ``bench`` (benchmarks). Results go to stdout; errors go to
stderr as one line, with exit status 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NamedTuple, TextIO

from mrcps import __version__
from mrcps.analysis.check import Finding, Severity, check_productions, fails
from mrcps.analysis.passthrough import expand_rules
from mrcps.cli_support import (
    OneLineParser,
    add_seed,
    add_steps,
    bounded,
    discard_reporters,
    interrupted,
    positive,
    seconds,
)
from mrcps.errors import (
    ConfigError,
    LimitError,
    MessageError,
    MissingExtraError,
    MrcpsError,
    RuleSyntaxError,
    WidthError,
    cut,
)
from mrcps.learning import cli as learning_cli
from mrcps.limits import MAX_ROBOTS, MAX_WIDTH
from mrcps.message_list import encode_messages
from mrcps.mrc.check import (
    CommandReader,
    command_reader,
    contradictory_productions,
    ownership_findings,
    program_command_reader,
)
from mrcps.mrc.commands import Codebook
from mrcps.mrc.config import SystemConfig, load_system, read_system_config, read_toml
from mrcps.mrc.program import RobotProgram, parse_program, read_token
from mrcps.mrc.system import MRCSystem, RobotSpec
from mrcps.mrc.tags import TagLayout
from mrcps.production import ProductionSet
from mrcps.rulefile import format_rules, format_text, parse_raw, parse_rules, read_rule_text
from mrcps.runtime import cli as runtime_cli
from mrcps.selection import POLICIES
from mrcps.sim import cli as sim_cli
from mrcps.system import MATCHERS, ProductionSystem
from mrcps.trace import EndRecord, StepRecord
from mrcps.view import cli as view_cli
from mrcps.world import Feed, OutsideWorld, Silence
from mrcps.xcs import cli as xcs_cli

__all__ = ["build_parser", "main"]


#: each subcommand's example, shown at the end of its ``--help`` (one vocabulary: issue 13)
EXAMPLES = {
    "run": "mrcps run examples/clyde.prs --init 00110 --steps 20",
    "check": "mrcps check examples/clyde.prs --json",
    "tags": "mrcps tags --robots 4 --payload 3",
    "fmt": "mrcps fmt examples/clyde.prs",
    "expand": "mrcps expand examples/clyde.prs",
    "bench": "mrcps bench paper --seconds 1",
    "sim": "mrcps sim fleet --steps 200 --seed 1 --render run.gif",
    "compare": "mrcps compare fleet fleet-nolock --seeds 5 --steps 300",
    "learn": "mrcps learn clyde --episodes 4 --episode-steps 200 --out learned.prs",
    "explain": "mrcps explain clyde --steps 500",
    "supervisor": "mrcps supervisor fleet --listen tcp/127.0.0.1:7447 --steps 200",
    "robot": "mrcps robot --id 1-4 --connect tcp/127.0.0.1:7447",
    "xcs": "mrcps xcs mux6 --problems 2000",
    "replay": "mrcps replay run.jsonl --render run.gif --from 100 --to 200",
    "export": "mrcps export run.jsonl --mcap run.mcap",
    "view": "mrcps view fleet --port 8765",
}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``mrcps``."""
    parser = OneLineParser(prog="mrcps", description="Production systems for multi-robot control.")
    parser.add_argument("--version", action="version", version=f"mrcps {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser("run", help="run a production system and print its trace")
    run.add_argument(
        "program",
        help="a .prs rule file, a robot-relative program (run by each robot it names, at least one), "
        "or a multi-robot system .toml file",
    )
    run.add_argument("--init", action="append", default=[], metavar="MSG", help="an initial message (repeatable)")
    run.add_argument("--feed", metavar="FEED.jsonl", help='external messages: lines {"step": t, "messages": [...]}')
    run.add_argument("--repeat-feed", action="store_true", help="replay the feed from its start when it runs out")
    add_steps(run, 1000)
    run.add_argument("--capacity", type=positive, metavar="M", help="list capacity m (default: file header, else none)")
    run.add_argument("--policy", choices=POLICIES, help="selection policy when the list overflows")
    add_seed(run, "the system file's seed, else 0")
    run.add_argument("--matcher", choices=MATCHERS, default="auto", help="matching engine (default auto)")
    run.add_argument("--internal-first", action="store_true", help="let external messages compete with internal ones")
    out = run.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="one JSON object per step, then an end line")
    run.add_argument("--quiet", action="store_true", help="print only the final line")
    del out

    check = sub.add_parser(
        "check",
        help="static checks: duplicates, dead productions, cover, command conflicts",
        description="Static checks of a rule file, a robot-relative program, a system or a scenario file. "
        "Each finding has a severity (error, warning, note) and a stable code; exit 1 when one is an error "
        "(or, with --strict, a warning). Example: mrcps check examples/clyde.prs --external '00***'",
    )
    check.add_argument("program", help="a .prs rule file or robot-relative program, or a system or scenario .toml file")
    check.add_argument(
        "--external",
        action="append",
        default=[],
        metavar="PATTERN",
        help="a possible external message pattern, added to the file's 'external' lines (repeatable)",
    )
    check.add_argument(
        "--cover-timeout",
        type=seconds,
        default=10.0,
        metavar="S",
        help="seconds the cover check may take; past them it is reported undecided (default 10)",
    )
    check.add_argument(
        "--codebook",
        choices=("default", "full"),
        default="default",
        help="codebook for the command-conflict check of a robot-relative .prs program (default: default)",
    )
    check.add_argument("--strict", action="store_true", help="warnings fail the check too (exit 1)")
    check.add_argument(
        "--plain",
        action="store_true",
        help="check a .prs file as a plain rule file only (§II), not also under the robot-program loader's "
        "rules (segment ownership)",
    )
    check.add_argument("--json", action="store_true", help="one JSON object (an array for a .toml file)")

    tags = sub.add_parser("tags", help="print the message tag layout of a multi-robot system")
    tags.add_argument(
        "--robots", type=bounded(1, MAX_ROBOTS, "MAX_ROBOTS"), required=True, metavar="R", help="number of robots r"
    )
    tags.add_argument(
        "--payload", type=bounded(1, MAX_WIDTH, "MAX_WIDTH"), required=True, metavar="K", help="payload bits k"
    )
    tags.add_argument("--json", action="store_true", help="the layout as one JSON object")

    fmt = sub.add_parser(
        "fmt",
        help="print a rule file in canonical form, comments kept",
        description="Print a rule file or robot-relative program in canonical form, comments kept. "
        "Example: mrcps fmt --check examples/*.prs",
    )
    fmt.add_argument("program", nargs="+", help="a .prs rule file or robot-relative program")
    fmt_mode = fmt.add_mutually_exclusive_group()
    fmt_mode.add_argument(
        "--check", action="store_true", help="print nothing; exit 1 (naming the files) when one is not canonical"
    )
    fmt_mode.add_argument("--write", action="store_true", help="rewrite each file in place when it is not canonical")

    expand = sub.add_parser("expand", help="expand action pass-through ('*') into 2^k productions")
    expand.add_argument("program", help="a .prs rule file")

    sim_cli.add_parser(sub)
    runtime_cli.add_parsers(sub)
    learning_cli.add_parsers(sub)
    xcs_cli.add_parser(sub)
    view_cli.add_parser(sub)

    bench = sub.add_parser("bench", help="run the benchmarks and print their figures")
    bench.add_argument(
        "workload",
        nargs="?",
        choices=("paper", "cover", "fleet", "scale", "all"),
        default="all",
        help="which benchmark (default all)",
    )
    bench.add_argument("--seconds", type=seconds, default=2.0, help="time budget per measurement, seconds (default 2)")
    bench.add_argument("--no-clips", action="store_true", help="skip the CLIPS comparison")
    bench.add_argument("--json", action="store_true", help="the figures as JSON")
    for name, command in sub.choices.items():
        # every subcommand: its one-line description on top and an example at the end of --help
        command.description = command.description or _help_of(sub, name)
        if name in EXAMPLES:
            command.epilog = f"example:\n  {EXAMPLES[name]}"
            command.formatter_class = argparse.RawDescriptionHelpFormatter
    return parser


def _help_of(sub: Any, name: str) -> str:
    """The one-line help a subcommand was added with."""
    for action in sub._choices_actions:
        if action.dest == name:
            return str(action.help or "")
    return ""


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
        config = _toml_config(args.program)
        config.options.setdefault("seed", 0)  # --seed's one default: the file's seed, else 0
        return config.build(
            capacity=args.capacity,
            policy=args.policy,
            seed=args.seed,
            external_first=False if args.internal_first else None,
        )
    _, plain, program = _read_prs(args.program)
    if program is not None:  # a robot-relative program: every robot it names runs it
        robots, payload = _program_layout(program, 1)
        specs = [RobotSpec(f"robot{j}", program) for j in range(1, robots + 1)]
        try:
            return MRCSystem(
                specs,
                payload=payload,
                capacity=args.capacity if args.capacity is not None else program.capacity,
                policy=args.policy or program.policy,
                seed=args.seed,
                external_first=not args.internal_first,
                matcher=args.matcher,
            )
        except ConfigError as exc:
            raise ConfigError(exc.reason if exc.path else str(exc), path=program.path) from None
    assert plain is not None  # _read_prs returns one or the other
    return ProductionSystem(
        plain,
        capacity=args.capacity,
        policy=args.policy,
        seed=0 if args.seed is None else args.seed,
        external_first=not args.internal_first,
        matcher=args.matcher,
    )


def _cmd_run(args: argparse.Namespace, out: TextIO) -> int:
    if args.repeat_feed and not args.feed:
        raise ConfigError("--repeat-feed needs --feed")
    system = _make_system(args)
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
    if end.end == "halt" and end.step == 0:  # nothing was ever on the list: say why (issue 20)
        hint = (
            "the feed posts nothing at step 0"
            if args.feed
            else "give --init MSG, --feed FEED.jsonl, or run a scenario with mrcps sim"
        )
        why = "the list is empty at step 0, so no production can fire"
        print(f"mrcps run: halted at step 0: {why}; {hint}", file=sys.stderr)
    return 0


def _read_prs(path: str) -> tuple[str, ProductionSet | None, RobotProgram | None]:
    """A ``.prs`` file read as a plain rule file, or else as a robot-relative program.

    When it is neither, the error is the one of the grammar that read further into the file.
    """
    text = read_rule_text(path)
    try:
        return text, parse_rules(text, path=path), None
    except RuleSyntaxError as plain:
        try:
            return text, None, parse_program(text, path=path)
        except RuleSyntaxError as relative:
            raise relative if (relative.line, relative.column) > (plain.line, plain.column) else plain from None


def _check_patterns(patterns: Sequence[str], width: int) -> tuple[str, ...]:
    for p in patterns:
        if not re.fullmatch(r"[01*]+", p):
            raise ConfigError(f"not a pattern over {{0,1,*}}: {cut(p)}", option="--external")
        if len(p) != width:
            raise ConfigError(f"pattern {cut(p)} has {len(p)} bits, expected {width}", option="--external")
    return tuple(patterns)


def _program_layout(program: RobotProgram, least: int) -> tuple[int, int]:
    """(robots, payload) of the smallest system a robot-relative program fits: at least ``least``
    robots and every robot it names, a payload wide enough for its addressed content."""
    tokens = [t.lstrip("~") for raw in program.productions for t in (*raw.conditions, raw.action)]
    heads = [t[1:].split(":", 1) for t in tokens if t.startswith("@")]
    named = [int(n) for head, _ in heads for n in re.findall(r"[0-9]+", head)]
    robots = max([least, *named])
    if robots > MAX_ROBOTS:
        raise LimitError("robots", robots, MAX_ROBOTS, path=program.path)
    addressed = max([0, *(len(bits) for head, bits in heads if ">" in head)])
    return robots, max(program.payload, addressed + TagLayout(robots, 1).primary_bits)


def _program_set(program: RobotProgram, codebook: str) -> tuple[ProductionSet, CommandReader]:
    """A program with absolute references, compiled for robot 1 of the smallest system it fits.

    Checked alone, its robot is not alone: what other robots post (posted-global and addressed
    messages), the supervisor's global messages and, when the program declares no external lines,
    its camera's external segment are assumed possible.
    """
    robots, payload = _program_layout(program, 2)
    try:
        layout = TagLayout(robots, payload)
        compiled = program.compile(layout, 1)
    except ConfigError as exc:
        raise ConfigError(exc.reason if exc.path else str(exc), path=program.path) from None
    i, k = layout.primary_bits, payload
    others = ["*" * i + "11" + "*" * k, "0" * (i + 2) + "*" * k]
    if not program.externals:
        others.append(layout.primary(1) + "00" + "*" * k)
    ps = dataclasses.replace(compiled, externals=(*compiled.externals, *others))
    if payload < (3 if codebook == "default" else 4):
        return ps, lambda _action: None
    prefix = layout.segment(1, "control").pattern[: layout.tag_bits]
    return ps, command_reader(prefix, Codebook.named(codebook, payload), payload)


def _toml_config(path: str) -> SystemConfig:
    """The system tables of a system file, or of a scenario file (its world left out: ``run``
    has no simulated world, its outside world is ``--init`` and ``--feed``)."""
    data = read_toml(Path(path))
    if {"scenario", "world", "payoff"} & set(data):
        from mrcps.sim.scenario import load_scenario

        scenario = load_scenario(path)
        config = scenario.system
        config.options.setdefault("seed", scenario.seed)
        return config
    return read_system_config(path)


def _toml_system(path: str) -> MRCSystem:
    """The multi-robot system of a system file, or of a scenario file (``[scenario]``, ``[world]``)."""
    data = read_toml(Path(path))
    if {"scenario", "world", "payoff"} & set(data):
        from mrcps.sim.scenario import load_scenario

        return load_scenario(path).system.build()
    return load_system(path)


class _Checked(NamedTuple):
    """One production set that ``check`` examines, and where its productions were written."""

    name: str  # the robot's name in a system file, else ""
    ps: ProductionSet
    command_of: CommandReader
    externals: tuple[str, ...]
    path: str  # the file its productions come from
    lines: dict[str, int]  # production label -> line in ``path``
    loader: tuple[Finding, ...] = ()  # what the robot-program loader refuses (a plain file read as a program)


def _program_lines(program: RobotProgram, prefix: str = "") -> dict[str, int]:
    return {prefix + label: raw.line for raw, label in zip(program.productions, program.labels, strict=True)}


def _checked_sets(args: argparse.Namespace) -> list[_Checked]:
    """Each set that ``check`` examines, with its externals: the set's ``external`` lines plus
    the ``--external`` patterns."""
    if args.program.endswith(".toml"):
        mrc = _toml_system(args.program)
        extra = _check_patterns(args.external, mrc.width)
        out = []
        for j, (spec, ps, book) in enumerate(zip(mrc.specs, mrc.sets, mrc.codebooks, strict=True), 1):
            seg, k = mrc.layout.segment(j, "control"), mrc.layout.payload
            reader = command_reader(seg.pattern[: mrc.layout.tag_bits], book, k)
            lines = _program_lines(spec.program, f"{spec.name}.")
            out.append(_Checked(spec.name, ps, reader, (*ps.externals, *extra), spec.program.path, lines))
        return out
    text, plain, program = _read_prs(args.program)
    if plain is not None:
        extra = _check_patterns(args.external, plain.width)
        raws, _ = parse_raw(text, path=args.program)
        lines = {raw.label or f"p{i}": raw.line for i, raw in enumerate(raws, 1)}
        reader = program_command_reader(plain.width, args.codebook)
        loader = () if args.plain else tuple(ownership_findings(plain))  # as mrcps sim would load it
        return [_Checked("", plain, reader, (*plain.externals, *extra), args.program, lines, loader)]
    assert program is not None  # _read_prs returns one or the other
    extra = _check_patterns(args.external, program.payload + 2)
    ps, reader = _program_set(dataclasses.replace(program, externals=(*program.externals, *extra)), args.codebook)
    return [_Checked("", ps, reader, ps.externals, args.program, _program_lines(program))]


def _located(findings: list[Finding], path: str, lines: dict[str, int]) -> list[Finding]:
    """Each finding at ``path:line`` of its first production (``path`` alone for the whole set)."""
    out = []
    for f in findings:
        line = lines.get(f.labels[0]) if f.labels else None
        out.append(f.located(f"{path}:{line}" if line is not None else path))
    return out


def _counts(findings: list[Finding]) -> dict[str, int]:
    return {s.value: sum(f.severity is s for f in findings) for s in Severity}


def _cmd_check(args: argparse.Namespace, out: TextIO) -> int:
    results = []
    for c in _checked_sets(args):
        if not len(c.ps):  # a robot driven by another controller (random): no productions to check
            continue
        report = check_productions(c.ps, c.externals, cover_timeout=args.cover_timeout)
        contradictions = contradictory_productions(c.ps, c.command_of, c.externals, blocked=report.blocked)
        findings = _located([*c.loader, *report.findings, *(x.finding() for x in contradictions)], c.path, c.lines)
        obj = report.to_json()
        ok = not fails(findings, strict=args.strict)
        obj.update(ok=ok, findings=[f.to_json() for f in findings], summary=_counts(findings))
        obj["contradictory_commands"] = [x.to_json() for x in contradictions]
        results.append((c, findings, {"robot": c.name, **obj} if c.name else obj))
    status = 0 if all(obj["ok"] for *_, obj in results) else 1
    if args.json:
        objs = [obj for *_, obj in results]
        out.write(json.dumps(objs if args.program.endswith(".toml") else objs[0]) + "\n")
        return status
    if not results:
        out.write("no productions to check: every robot has another controller\n")
    for c, findings, obj in results:
        if c.name:
            out.write(f"== {c.name}\n")
        out.writelines(f"{f}\n" for f in findings)
        if obj["covers"]:
            negated = any(x.negated for p in c.ps for x in p.conditions)
            out.write(
                "cover: every one-message list satisfies some production"
                + (
                    " (with negated conditions, a longer list may not)\n"
                    if negated
                    else ", so every non-empty list does\n"
                )
            )
        n = obj["summary"]
        counts = ", ".join(f"{n[s.value]} {s.value}{'' if n[s.value] == 1 else 's'}" for s in Severity)
        verdict = "ok" if obj["ok"] else "problems found" + (" (--strict)" if args.strict and n["warning"] else "")
        out.write(f"{len(c.ps)} productions, width {c.ps.width}: {counts}: {verdict}\n")
    return status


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


def _formatted(path: str) -> tuple[str, str]:
    """(text, canonical text) of a rule file or robot-relative program."""
    text, plain, _ = _read_prs(path)
    return text, format_text(text, path=path, token=None if plain is not None else read_token)


def _cmd_fmt(args: argparse.Namespace, out: TextIO) -> int:
    status = 0
    for path in args.program:
        text, canonical = _formatted(path)
        if args.check:
            if canonical != text:
                out.write(f"{path}: not in canonical form\n")
                status = 1
        elif args.write:
            if canonical != text:
                tmp = f"{path}.mrcps-fmt.tmp"
                with open(tmp, "w", encoding="utf-8", newline="") as f:
                    f.write(canonical)
                os.replace(tmp, path)
                print(f"mrcps: reformatted {path}", file=sys.stderr)
        else:
            out.write(canonical)
    return status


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


#: an optional library → the extra that installs it
EXTRAS = {
    "gymnasium": "xcs",
    "pettingzoo": "pettingzoo",
    "zenoh": "distributed",
    "PIL": "render",
    "matplotlib": "render",
    "tqdm": "render",
    "numba": "fast",
    "clips": "bench",
    "xcs": "bench",
    "aiohttp": "view",
    "mcap": "viz",
}


def _missing_extra(exc: ModuleNotFoundError) -> MissingExtraError | None:
    """A missing optional library as the extra to install (``None``: not an optional library)."""
    top = (exc.name or "").partition(".")[0]
    return MissingExtraError(EXTRAS[top], top) if top in EXTRAS else None


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``mrcps`` with ``argv`` (default: the process arguments); return the exit status.

    The one error boundary: every project error (:class:`~mrcps.errors.MrcpsError`) and every
    ``OSError`` is one line on stderr and exit status 2; a missing optional library names the
    ``pip install 'mrcps[extra]'`` that brings it; Ctrl-C prints what the run has measured so
    far (``mrcps sim``: its metrics) and exits with 130.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    out = sys.stdout
    try:
        return COMMANDS[args.command](args, out)
    except BrokenPipeError:
        _quiet_stdout()
        return 0
    except KeyboardInterrupt:
        try:
            interrupted()
            out.flush()
        except (BrokenPipeError, KeyboardInterrupt):
            pass
        print(f"mrcps {args.command}: interrupted", file=sys.stderr)
        return 130
    except ModuleNotFoundError as exc:
        extra = _missing_extra(exc)
        if extra is None:
            raise
        print(f"mrcps: error: {extra}", file=sys.stderr)
        return 2
    except (MrcpsError, OSError) as exc:
        print(f"mrcps: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    finally:
        discard_reporters()


def _one_line(exc: BaseException) -> str:
    """An error as one line: an ``OSError`` with its file, anything cut to a readable length."""
    if isinstance(exc, OSError) and not isinstance(exc, MrcpsError):
        where = f"{exc.filename}: " if exc.filename else ""
        text = f"{where}{exc.strerror or exc}"
    else:
        text = str(exc)
    text = " ".join(text.split())
    return text if len(text) <= 400 else text[:397] + "..."


def _quiet_stdout() -> None:
    """After a broken pipe: point stdout at /dev/null so the interpreter's final flush is silent."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":
    raise SystemExit(main())

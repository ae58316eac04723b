"""The commands on rule files: ``check``, ``tags``, ``fmt`` and ``expand`` of ``mrcps`` (:mod:`mrcps.cli`).

``check`` runs the static checks (:mod:`mrcps.analysis.check`, the contradictory-command check of
:mod:`mrcps.mrc.check`) on a rule file, a robot-relative program, or a system or scenario file;
``tags`` prints the tag layout of a multi-robot system; ``fmt`` prints a rule file or program in
canonical form; ``expand`` expands action pass-through. :func:`read_prs` reads a ``.prs`` file as
either grammar, for ``run`` too.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple, TextIO

from mrcps.analysis.check import Finding, Severity, check_productions, fails
from mrcps.analysis.passthrough import expand_rules
from mrcps.cli_support import bounded, seconds
from mrcps.errors import ConfigError, RuleSyntaxError, cut
from mrcps.limits import MAX_ROBOTS, MAX_WIDTH
from mrcps.mrc.check import (
    CommandReader,
    command_reader,
    contradictory_productions,
    ownership_findings,
    program_command_reader,
)
from mrcps.mrc.commands import Codebook
from mrcps.mrc.config import load_system, read_toml
from mrcps.mrc.program import RobotProgram, parse_program, read_token
from mrcps.mrc.system import MRCSystem
from mrcps.mrc.tags import TagLayout
from mrcps.production import ProductionSet
from mrcps.rulefile import format_rules, format_text, parse_rules_with_lines, read_rule_text

__all__ = ["PrsFile", "add_parsers", "read_prs", "run_check", "run_expand", "run_fmt", "run_tags"]


def add_parsers(sub: Any) -> None:
    """Add ``check``, ``tags``, ``fmt`` and ``expand`` to the subcommands ``sub``."""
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


class PrsFile(NamedTuple):
    """A ``.prs`` file read as a plain rule file (``plain``, with each production's ``lines``) or
    else as a robot-relative program (``program``)."""

    text: str
    plain: ProductionSet | None
    program: RobotProgram | None
    lines: dict[str, int]  # label -> line, of a plain rule file


def read_prs(path: str) -> PrsFile:
    """A ``.prs`` file read as a plain rule file, or else as a robot-relative program.

    When it is neither, the error is the one of the grammar that read further into the file.
    """
    text = read_rule_text(path)
    try:
        ps, lines = parse_rules_with_lines(text, path=path)
        return PrsFile(text, ps, None, lines)
    except RuleSyntaxError as plain:
        try:
            return PrsFile(text, None, parse_program(text, path=path), {})
        except RuleSyntaxError as relative:
            raise relative if (relative.line, relative.column) > (plain.line, plain.column) else plain from None


def _check_patterns(patterns: Sequence[str], width: int) -> tuple[str, ...]:
    for p in patterns:
        if not re.fullmatch(r"[01*]+", p):
            raise ConfigError(f"not a pattern over {{0,1,*}}: {cut(p)}", option="--external")
        if len(p) != width:
            raise ConfigError(f"pattern {cut(p)} has {len(p)} bits, expected {width}", option="--external")
    return tuple(patterns)


def _program_set(program: RobotProgram, codebook: str) -> tuple[ProductionSet, CommandReader]:
    """A program with absolute references, compiled for robot 1 of the smallest system it fits.

    Checked alone, its robot is not alone: what other robots post (posted-global and addressed
    messages), the supervisor's global messages and, when the program declares no external lines,
    its camera's external segment are assumed possible.
    """
    robots, payload = program.smallest_system(2)
    try:
        layout = TagLayout(robots, payload)
        compiled = program.compile(layout, 1)
    except ConfigError as exc:
        raise ConfigError(exc.reason if exc.path else str(exc), path=program.path) from None
    others = [layout.segment_pattern(None, "posted-global"), layout.segment_pattern(kind="global")]
    if not program.externals:
        others.append(layout.segment_pattern(1, "external"))
    ps = dataclasses.replace(compiled, externals=(*compiled.externals, *others))
    if payload < (3 if codebook == "default" else 4):
        return ps, lambda _action: None
    return ps, command_reader(layout.tag(1, "control"), Codebook.named(codebook, payload), payload)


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
            reader = command_reader(mrc.layout.tag(j, "control"), book, mrc.layout.payload)
            lines = _program_lines(spec.program, f"{spec.name}.")
            out.append(_Checked(spec.name, ps, reader, (*ps.externals, *extra), spec.program.path, lines))
        return out
    _, plain, program, lines = read_prs(args.program)
    if plain is not None:
        extra = _check_patterns(args.external, plain.width)
        reader = program_command_reader(plain.width, args.codebook)
        loader = () if args.plain else tuple(ownership_findings(plain))  # as mrcps sim would load it
        return [_Checked("", plain, reader, (*plain.externals, *extra), args.program, lines, loader)]
    assert program is not None  # read_prs returns one or the other
    extra = _check_patterns(args.external, program.width)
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


def run_check(args: argparse.Namespace, out: TextIO) -> int:
    """Run ``mrcps check``; return the exit status."""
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


def run_tags(args: argparse.Namespace, out: TextIO) -> int:
    """Run ``mrcps tags``; return the exit status."""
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


def run_expand(args: argparse.Namespace, out: TextIO) -> int:
    """Run ``mrcps expand``; return the exit status."""
    out.write(format_rules(expand_rules(read_rule_text(args.program), path=args.program)))
    return 0


def _formatted(path: str) -> tuple[str, str]:
    """(text, canonical text) of a rule file or robot-relative program."""
    text, plain, _, _ = read_prs(path)
    return text, format_text(text, path=path, token=None if plain is not None else read_token)


def run_fmt(args: argparse.Namespace, out: TextIO) -> int:
    """Run ``mrcps fmt``; return the exit status."""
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

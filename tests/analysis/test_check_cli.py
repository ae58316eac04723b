"""``mrcps check`` and ``mrcps fmt`` over every shipped file, and the check's bounds (issue 13)."""

from __future__ import annotations

import json
import random

import pytest
from conftest import ROOT
from hypothesis import given, settings
from hypothesis import strategies as st

from mrcps.analysis.check import KINDS, blocking_condition, blocking_conditions, possible_messages
from mrcps.cli import main
from mrcps.production import Condition, Production, ProductionSet

EXAMPLES = ROOT / "examples"
PROGRAMS = sorted(EXAMPLES.glob("*.prs"))
TOMLS = sorted(EXAMPLES.glob("*.toml")) + sorted((EXAMPLES / "scenarios").glob("*.toml"))


def run_cli(capsys, *args: str) -> tuple[int, str, str]:  # type: ignore[no-untyped-def]
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("path", PROGRAMS + TOMLS, ids=lambda p: p.name)
def test_check_reads_every_shipped_file(capsys, path) -> None:  # type: ignore[no-untyped-def]
    code, out, err = run_cli(capsys, "check", str(path), "--json")
    assert code in (0, 1) and err == "", err
    reports = json.loads(out)
    for report in reports if isinstance(reports, list) else [reports]:
        assert report["ok"] == (code == 0 or report["ok"]) and report["cover"] in ("covered", "not covered")
        for f in report["findings"]:  # every finding of a registered kind, at its kind's severity
            assert KINDS[f["code"]].severity.value == f["severity"] and f["where"].startswith(str(EXAMPLES))


@pytest.mark.parametrize("path", PROGRAMS, ids=lambda p: p.name)
def test_every_shipped_program_is_canonical(capsys, path) -> None:  # type: ignore[no-untyped-def]
    code, out, err = run_cli(capsys, "fmt", "--check", str(path))
    assert (code, out, err) == (0, "", "")
    code, out, _ = run_cli(capsys, "fmt", str(path))
    assert code == 0 and out == path.read_text()  # comments and alignment kept


def test_fmt_check_and_write(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    f = tmp_path / "messy.prs"
    f.write_bytes(b"\xef\xbb\xbf# keep me\r\n\r\n\r\nx:   0_0011,~1****  /10000 strength=0.50  # and me\r\n")
    code, out, _ = run_cli(capsys, "fmt", "--check", str(f))
    assert code == 1 and out == f"{f}: not in canonical form\n"
    code, out, err = run_cli(capsys, "fmt", "--write", str(f))
    assert code == 0 and out == "" and "reformatted" in err
    assert f.read_text() == "# keep me\n\nwidth 5\nx:   0_0011, ~1**** / 10000 strength=0.5  # and me\n"
    assert run_cli(capsys, "fmt", "--check", str(f))[0] == 0


def test_check_external_adds_to_the_file_lines(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    f = tmp_path / "ext.prs"
    f.write_text("external 00**\na: 00** / 1000\nb: 11** / 0100\nc: 1000 / 0000\nd: 0*** / 0111\n")
    code, out, _ = run_cli(capsys, "check", str(f), "--json")
    assert [n["label"] for n in json.loads(out)["never_fire"]] == ["b"]
    code, out, _ = run_cli(capsys, "check", str(f), "--external", "11**", "--json")
    report = json.loads(out)
    assert report["never_fire"] == [] and report["externals"] == ["00**", "11**"]
    code, _, err = run_cli(capsys, "check", str(f), "--external", "1*")
    assert code == 2 and "--external: pattern '1*' has 2 bits, expected 4" in err


def test_contradictions_and_a_failing_cover_are_notes(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    covered = tmp_path / "covered.prs"
    covered.write_text("external 0****\na: 0**** / 10011\nb: 1**** / 10011\n")
    code, out, _ = run_cli(capsys, "check", str(covered))
    assert code == 0 and out.endswith("2 productions, width 5: 0 errors, 0 warnings, 0 notes: ok\n")
    gap = tmp_path / "gap.prs"
    gap.write_text("external 0****\na: 0**** / 11011\nb: 11*** / 10011\n")
    for strict in ((), ("--strict",)):  # notes never fail, not even under --strict
        code, out, _ = run_cli(capsys, "check", str(gap), "--json", *strict)
        assert code == 0 and json.loads(out)["ok"] is True and json.loads(out)["cover"] == "not covered"
        assert [(f["code"], f["severity"]) for f in json.loads(out)["findings"]] == [("not-covered", "note")]
    clash = tmp_path / "clash.prs"
    clash.write_text("external 0****\na: 0**** / 10000\nb: 0**** / 10011\nc: 1**** / 10011\n")  # HALT and FAST together
    code, out, _ = run_cli(capsys, "check", str(clash), "--json")
    report = json.loads(out)
    assert code == 0 and report["ok"] is True and report["covers"] is True and report["contradictory_commands"]
    assert report["findings"][0] == {
        "code": "contradictory-commands",
        "severity": "note",
        "where": f"{clash}:2",
        "why": "a (HALT) and b (FAST) can post contradictory commands in one step; the conflict resolver decides",
        "labels": ["a", "b"],
    }
    assert report["summary"] == {"error": 0, "warning": 0, "note": 2}  # a and c clash too


def test_the_papers_program_passes_with_notes(capsys) -> None:  # type: ignore[no-untyped-def]
    # issue 20: the paper's own program (section IV), the example of check --help, exits 0
    code, out, err = run_cli(capsys, "check", str(EXAMPLES / "clyde.prs"))
    lines = out.splitlines()
    assert code == 0 and err == "" and lines[-1] == "7 productions, width 5: 0 errors, 0 warnings, 8 notes: ok"
    assert sum(": note[contradictory-commands]: " in x for x in lines) == 7
    assert f"{EXAMPLES / 'clyde.prs'}:14: note[contradictory-commands]: halt_far_elephant (HALT) and chase_rats" in out
    code, out, _ = run_cli(capsys, "check", str(EXAMPLES / "clyde.prs"), "--json", "--strict")
    report = json.loads(out)
    assert code == 0 and report["ok"] is True and {f["severity"] for f in report["findings"]} == {"note"}
    assert all(set(f) == {"code", "severity", "where", "why", "labels"} for f in report["findings"])


def test_warnings_fail_only_under_strict(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    f = tmp_path / "dup.prs"
    f.write_text("# a copy and a dead one\na: 1* / 01\nb: 1* / 01\nc: 00 / 11\n")
    code, out, _ = run_cli(capsys, "check", str(f), "--external", "1*")
    assert code == 0 and f"{f}:2: warning[duplicate-productions]: a, b have the same" in out
    assert f"{f}:4: warning[never-fires]: c never fires: condition 00" in out
    assert out.endswith(": 0 errors, 2 warnings, 1 note: ok\n")
    code, out, _ = run_cli(capsys, "check", str(f), "--external", "1*", "--strict")
    assert code == 1 and out.endswith(": 0 errors, 2 warnings, 1 note: problems found (--strict)\n")
    code, out, _ = run_cli(capsys, "check", str(f), "--external", "1*", "--strict", "--json")
    assert code == 1 and json.loads(out)["ok"] is False and json.loads(out)["duplicates"] == [["a", "b"]]


def test_cover_check_is_bounded_and_reports_undecided(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    # random 3-SAT at the threshold, 600 variables: each condition fixes 3 bits (hard for any solver)
    rnd, n = random.Random(2), 600
    lines = []
    for i in range(int(4.26 * n)):
        bits = ["*"] * n
        for v in rnd.sample(range(n), 3):
            bits[v] = rnd.choice("01")
        lines.append(f"r{i}: {''.join(bits)} / {'1' * n}")
    f = tmp_path / "hard.prs"
    f.write_text(f"external {'*' * n}\n" + "\n".join(lines) + "\n")
    code, out, _ = run_cli(capsys, "check", str(f), "--cover-timeout", "0.2", "--json")
    report = json.loads(out)
    assert code == 0 and report["cover"] == "undecided" and report["covers"] is None and report["ok"] is True
    code, out, _ = run_cli(capsys, "check", str(f), "--cover-timeout", "0.2")
    assert "cover: undecided" in out
    with pytest.raises(SystemExit) as info:  # argparse refuses it: exit 2
        main(["check", str(f), "--cover-timeout", "nan"])
    assert info.value.code == 2


def test_check_accepts_robot_relative_programs_and_scenarios(capsys) -> None:  # type: ignore[no-untyped-def]
    code, out, err = run_cli(capsys, "check", str(EXAMPLES / "locks-4x4.prs"))
    assert code in (0, 1) and "34 productions" in out and err == ""
    assert f"{EXAMPLES / 'locks-4x4.prs'}:" in out  # findings name the line of the program
    code, out, err = run_cli(capsys, "check", str(EXAMPLES / "scenarios" / "relay.toml"))
    assert (code in (0, 1) and "== chaser" in out) or "== spotter" in out
    code, out, _ = run_cli(capsys, "check", str(EXAMPLES / "scenarios" / "clyde-random.toml"))
    assert code == 0 and "no productions to check" in out


@st.composite
def production_sets(draw: st.DrawFn) -> tuple[ProductionSet, list[str]]:
    width = draw(st.sampled_from([3, 5, 8, 70]))
    masks = draw(st.lists(st.text("01*", min_size=width, max_size=width), min_size=1, max_size=4))

    def pattern() -> str:
        return "".join(c if c == "*" else draw(st.sampled_from("01")) for c in draw(st.sampled_from(masks)))

    prods = []
    for i in range(draw(st.integers(1, 12))):
        conds = tuple(Condition(pattern(), draw(st.booleans())) for _ in range(draw(st.integers(1, 3))))
        prods.append(Production(conds, draw(st.text("01", min_size=width, max_size=width)), f"q{i}"))
    externals = [pattern() for _ in range(draw(st.integers(0, 2)))]
    return ProductionSet(tuple(prods), width), externals


@settings(max_examples=150, deadline=None)
@given(production_sets())
def test_blocking_conditions_agree_with_the_reference(case) -> None:  # type: ignore[no-untyped-def]
    ps, externals = case
    possible = possible_messages(ps, externals)
    assert blocking_conditions(ps, externals) == [blocking_condition(p, possible) for p in ps]


def test_expand_refuses_an_expansion_past_the_production_limit(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    f = tmp_path / "pt.prs"
    f.write_text("x: " + "*" * 40 + " / " + "*" * 40 + "\n")
    code, out, err = run_cli(capsys, "expand", str(f))
    assert code == 2 and out == "" and "2^40 productions" in err and "1,000,000" in err


def test_check_reports_what_the_program_loader_refuses_as_an_error(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    """Issue 21, item 2: a file ``mrcps sim`` refuses as a program is not "ok" to ``check``."""
    bad = tmp_path / "ext.prs"
    bad.write_text("width 5\nexternal 00***\na: 00011 / 00111\nb: 00111 / 10000\n")
    code, out, err = run_cli(capsys, "sim", "clyde", "--program", str(bad), "--steps", "3")
    assert code == 2 and "external segment" in err  # the loader refuses it
    code, out, _ = run_cli(capsys, "check", str(bad))
    assert code == 1
    assert (
        f"{bad}:3: error[unowned-segment]: as a robot program, a's action 00111 is in the robot's own external" in out
    )
    code, out, _ = run_cli(capsys, "check", str(bad), "--json")
    assert code == 1 and json.loads(out)["summary"]["error"] == 1
    code, out, _ = run_cli(capsys, "check", str(bad), "--plain")  # as a plain rule file (§II) it is fine
    assert code == 0 and "unowned-segment" not in out


@settings(max_examples=150, deadline=None)
@given(
    st.lists(
        st.tuples(st.text("01*", min_size=4, max_size=4), st.text("01", min_size=4, max_size=4)), min_size=1, max_size=6
    )
)
def test_check_errors_exactly_when_the_program_loader_refuses(rows) -> None:  # type: ignore[no-untyped-def]
    from mrcps.errors import RuleSyntaxError
    from mrcps.mrc.check import ownership_findings
    from mrcps.mrc.program import parse_program
    from mrcps.rulefile import parse_rules

    text = "".join(f"p{i}: {c} / {a}\n" for i, (c, a) in enumerate(rows))
    try:
        parse_program(text)
        refused = False
    except RuleSyntaxError:
        refused = True
    assert bool(ownership_findings(parse_rules(text))) == refused

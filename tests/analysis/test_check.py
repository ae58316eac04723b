"""Static checks: duplicates, dead productions, cover."""

from __future__ import annotations

import pytest
from conftest import CLYDE

from mrcps import check_productions, load_rules, parse_rules
from mrcps.analysis.check import KINDS, Finding, Severity, fails, finding_kind, intersect
from mrcps.mrc.check import CONTRADICTORY


def test_clyde_is_clean_but_not_a_cover() -> None:
    report = check_productions(load_rules(CLYDE))
    assert report.duplicates == [] and report.never_fire == []
    # a list on which nothing fires is a note, as the paper's own program is not a cover (issue 20)
    assert report.ok and report.to_json()["ok"] is True and report.to_json()["cover"] == "not covered"
    assert [(f.code, f.severity) for f in report.findings] == [("not-covered", Severity.NOTE)]
    assert not report.cover.covered and report.cover.witness is not None
    # the witness really makes no production fire
    assert not any(p.satisfied_by([report.cover.witness]) for p in load_rules(CLYDE))


def test_duplicates_and_never_firing() -> None:
    ps = parse_rules(
        "external 00**\n"
        "a: 00*1, 0001 / 1000\n"
        "b: 0001, 00*1 / 1000\n"  # same conditions as a set, same action
        "c: 11** / 0100\n"  # nothing posts 11**
        "d: 1000 / 0100\n"  # a's action
        "e: 01**, ~11** / 0000\n"  # 0100 is posted by c and d
    )
    report = check_productions(ps)
    assert report.duplicates == [["a", "b"]]
    assert report.never_fire == [("c", "11**")]
    assert report.ok  # warnings, not errors
    assert [(f.code, f.severity.value, f.labels) for f in report.findings] == [
        ("duplicate-productions", "warning", ("a", "b")),
        ("never-fires", "warning", ("c",)),
        ("not-covered", "note", ()),
    ]
    assert fails(report.findings, strict=True) and not fails(report.findings)
    assert report.to_json()["cover_excluded"] == []  # e, with its negated condition, is in the cover (issue 21)
    # with another declared external set, c becomes live
    assert check_productions(ps, ["11**"]).never_fire == [("a", "00*1"), ("b", "0001")]


def test_cover_uses_conjunction_intersections() -> None:
    assert intersect(["1**", "*0*"]) == "10*" and intersect(["1*", "0*"]) is None
    ps = parse_rules("a: 1*, *0 / 00\nb: 0* / 00\nc: 11 / 00\n")
    assert check_productions(ps).cover.covered
    ps = parse_rules("a: 1*, 0* / 00\nb: 0* / 00\n")
    report = check_productions(ps)
    assert not report.cover.covered and report.cover.witness is not None
    assert report.cover.witness.startswith("1")  # a never fires


def test_every_finding_kind_has_a_stable_code_and_severity() -> None:
    # the published table (docs): a code never changes its name or its severity
    assert {c: k.severity.value for c, k in KINDS.items()} == {
        "duplicate-productions": "warning",
        "never-fires": "warning",
        "not-covered": "note",
        "cover-undecided": "note",
        "no-externals": "note",
        "contradictory-commands": "note",
        "unowned-segment": "error",
    }
    assert CONTRADICTORY is KINDS["contradictory-commands"]
    with pytest.raises(ValueError, match="already registered"):
        finding_kind("never-fires", Severity.ERROR, "a second meaning")
    assert KINDS["never-fires"].severity is Severity.WARNING


def test_only_errors_fail_and_warnings_fail_when_strict() -> None:
    note, warning, error = (Finding("x", s, "why") for s in (Severity.NOTE, Severity.WARNING, Severity.ERROR))
    assert not fails([note]) and not fails([note], strict=True)
    assert not fails([warning, note]) and fails([warning], strict=True)
    assert fails([error]) and fails([note, error], strict=True) and not fails([])


def test_a_finding_is_one_line_with_where_severity_and_code() -> None:
    f = KINDS["never-fires"].at("c never fires", ["c"])
    assert str(f) == "c: warning[never-fires]: c never fires"
    located = f.located("x.prs:4")
    assert str(located) == "x.prs:4: warning[never-fires]: c never fires"
    assert located.to_json() == {
        "code": "never-fires",
        "severity": "warning",
        "where": "x.prs:4",
        "why": "c never fires",
        "labels": ["c"],
    }
    assert all("\n" not in str(g) for g in check_productions(load_rules(CLYDE)).findings)

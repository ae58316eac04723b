"""Static checks: duplicates, dead productions, cover."""

from __future__ import annotations

from conftest import CLYDE

from mrcps import check_productions, load_rules, parse_rules
from mrcps.analysis.check import intersect


def test_clyde_is_clean_but_not_a_cover() -> None:
    report = check_productions(load_rules(CLYDE))
    assert report.duplicates == [] and report.never_fire == []
    # a list on which nothing fires is a failing cover check: not ok (issue 13)
    assert not report.ok and report.to_json()["ok"] is False and report.to_json()["cover"] == "not covered"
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
    assert not report.ok
    assert report.uncovered_excluded == ["e"]
    # with another declared external set, c becomes live
    assert check_productions(ps, ["11**"]).never_fire == [("a", "00*1"), ("b", "0001")]


def test_cover_uses_conjunction_intersections() -> None:
    assert intersect(["1**", "*0*"]) == "10*" and intersect(["1*", "0*"]) is None
    ps = parse_rules("a: 1*, *0 / 00\nb: 0* / 00\nc: 11 / 00\n")
    assert check_productions(ps).cover.covered
    ps = parse_rules("a: 1*, 0* / 00\nb: 0* / 00\n")
    report = check_productions(ps)
    assert not report.cover.covered and report.cover.witness is not None
    assert report.cover.witness.startswith("1") and report.uncovered_excluded == ["a"]

"""``mrcps learn`` says what happened, and a written set never holds duplicates (issue 20, item 7)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from conftest import ROOT
from hypothesis import given
from hypothesis import strategies as st

from mrcps.cli import main
from mrcps.learning.ga import Rule
from mrcps.learning.train import distinct_rules, format_program, learned_program
from mrcps.rulefile import load_rules

BROKEN = ROOT / "examples" / "clyde-broken.prs"


def productions(path: Path) -> list[tuple[frozenset[str], str]]:
    return [(frozenset(str(c) for c in p.conditions), p.action) for p in load_rules(path)]


def test_learn_says_when_nothing_beat_the_starting_set(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out_file = tmp_path / "l.prs"
    args = ["learn", "clyde", "--episodes", "2", "--episode-steps", "100", "--restarts", "1", "--from", str(BROKEN)]
    assert main([*args, "--out", str(out_file)]) == 0
    out, _ = capsys.readouterr()
    line = out.splitlines()[-1]
    assert re.fullmatch(
        r"no candidate beat the starting set \(validation payoff -?\d+\.\d\d at episode 0\); "
        r"wrote it unchanged \(7 productions\)",
        line,
    ), line
    assert productions(out_file) == productions(BROKEN)  # the starting set, as it said
    assert main([*args, "--json"]) == 0
    report = json.loads(capsys.readouterr().out.splitlines()[0])
    assert report["improved"] is False and report["best"]["episode"] == 0 and report["best"]["restart"] == 1
    assert report["best"]["validation"] == max(v for _, v in report["validation"]) == report["validation"][0][1]


def test_a_learned_set_holds_no_duplicates(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out_file = tmp_path / "l.prs"
    args = ["learn", "clyde", "--episodes", "4", "--episode-steps", "200", "--restarts", "1", "--out", str(out_file)]
    assert main(args) == 0
    line = capsys.readouterr().out.splitlines()[-1]
    assert re.match(
        r"learned \d+ productions over 4 episodes; best validation payoff -?\d+\.\d\d at episode [1-4]", line
    )
    assert main(["check", str(out_file), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["duplicates"] == [] and "duplicate-productions" not in {f["code"] for f in report["findings"]}
    assert len(set(productions(out_file))) == len(productions(out_file))
    merged = int(re.search(r"(\d+) duplicates? merged", line).group(1))  # type: ignore[union-attr]
    assert merged > 0  # this run does breed copies: the test sees them merged, not absent


@given(
    st.lists(
        st.tuples(st.sampled_from(["00*", "0*1", "~10*"]), st.sampled_from(["101", "100"]), st.floats(0, 5)),
        max_size=12,
    )
)
def test_distinct_rules_keeps_one_of_each_and_the_strongest(specs: list[tuple[str, str, float]]) -> None:
    rules = [Rule([c], a, f"r{i}", s) for i, (c, a, s) in enumerate(specs)]
    kept, merged = distinct_rules(rules)
    keys = [(frozenset(r.conditions), r.action) for r in kept]
    assert len(keys) == len(set(keys)) == len({(frozenset(r.conditions), r.action) for r in rules})
    assert merged == len(rules) - len(kept)
    for r in kept:  # the strongest of its copies, the first of equals
        copies = [x for x in rules if (x.conditions, x.action) == (r.conditions, r.action)]
        assert r is max(copies, key=lambda x: x.strength)
    text = format_program(rules, 1, capacity=4)
    assert text.count(" / ") == len(kept) and (f"({merged} duplicate" in text) == (merged > 0)
    assert learned_program(rules, 1, capacity=4) == (text, kept, merged)  # merged once: what it wrote, counted
    assert "\nwidth 3\n" in text  # the program's width: its segment bits and payload


def test_a_protected_copy_is_the_one_kept() -> None:
    rules = [Rule(["00*"], "101", "strong", 9.0), Rule(["00*"], "101", "expert", 1.0, protected=True, source="expert")]
    assert [r.label for r in distinct_rules(rules)[0]] == ["expert"]

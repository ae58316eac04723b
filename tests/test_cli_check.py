"""The rule-file commands call domain functions: a program's robots and width, the layout's segments."""

from __future__ import annotations

import pytest

from mrcps.cli_check import read_prs
from mrcps.errors import LimitError
from mrcps.limits import MAX_ROBOTS
from mrcps.mrc.program import parse_program
from mrcps.mrc.tags import SECONDARY, TagLayout


@pytest.mark.parametrize("robots", [1, 3, 4, 9])
def test_segment_patterns_name_any_robots_segment_and_each_robots(robots: int) -> None:
    layout = TagLayout(robots, 5)
    i, k = layout.primary_bits, layout.payload
    for kind, bits in SECONDARY.items():
        assert layout.segment_pattern(None, kind) == "*" * i + bits + "*" * k
        for j in range(1, robots + 1):
            assert layout.segment_pattern(j, kind) == layout.segment(j, kind).pattern
            assert layout.tag(j, kind) == layout.primary(j) + bits
    assert layout.segment_pattern() == layout.segment().pattern == "0" * (i + 2) + "*" * k
    assert layout.tag(None, "global") == "0" * (i + 2)


def test_a_program_names_its_robots_and_the_width_its_addressed_content_needs() -> None:
    prog = parse_program("@5.posted:010 / 10001\n@2>3:1111, 00*** / @self>0:11\n~@*.posted:1** / 01000\n")
    assert prog.references() == [("5.posted", "010"), ("2>3", "1111"), ("self>0", "11"), ("*.posted", "1**")]
    assert prog.robots_named() == [2, 3, 5]
    assert prog.smallest_system(1) == (5, 4 + TagLayout(5, 1).primary_bits)
    assert prog.smallest_system(8) == (8, 4 + TagLayout(8, 1).primary_bits)
    plain = parse_program("00*** / 10001\n")
    assert plain.references() == [] and plain.robots_named() == [] and plain.smallest_system(2) == (2, 3)


def test_a_program_naming_a_robot_past_the_limit_is_refused_with_its_path() -> None:
    prog = parse_program(f"@{MAX_ROBOTS + 1}.posted:01 / 1001\n", path="big.prs")
    with pytest.raises(LimitError, match=r"big\.prs"):
        prog.smallest_system()


def test_a_plain_rule_file_is_read_once_with_its_lines(tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "a.prs"
    path.write_text("# two productions\na: 0* / 10\n\n10 / 01\n")
    prs = read_prs(str(path))
    assert prs.plain is not None and prs.program is None
    assert prs.lines == {"a": 2, "p2": 4}
    path.write_text("@global:1 / 101\n")
    prs = read_prs(str(path))
    assert prs.plain is None and prs.program is not None and prs.lines == {}

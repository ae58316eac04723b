"""Robot-relative programs compiled for any robot."""

from __future__ import annotations

import pytest
from conftest import CLYDE
from hypothesis import given
from hypothesis import strategies as st

from mrcps import ConfigError, RuleSyntaxError
from mrcps.mrc.program import load_program, parse_program
from mrcps.mrc.tags import TagLayout


def test_clyde_loads_unchanged_as_a_robot_relative_program() -> None:
    prog = load_program(CLYDE)
    assert prog.payload == 3 and prog.labels[0] == "ignore_humans_and_ducks"
    ps = prog.compile(TagLayout(3, 3), 2, prefix="r2.")
    assert [str(p) for p in ps][:2] == ["1000*0* / 1010001", "1000011 / 1010000"]
    assert ps[0].label == "r2.ignore_humans_and_ducks" and ps.externals == ("1000***",)
    assert prog.relative_set() is not None and len(prog.relative_set()) == 7  # type: ignore[arg-type]


def test_padding_conditions_with_stars_actions_with_zeros() -> None:
    ps = load_program(CLYDE).compile(TagLayout(1, 6), 1)
    assert str(ps.by_label("align_on_rats")) == "10011**** / 110100000"


def test_absolute_references() -> None:
    text = (
        "a: @global:1*1 / 01000\n"
        "b: @*.posted:111, ~@2.posted:000 / @self.posted:101\n"
        "c: @*>self:1, 00111 / @self>3:0\n"
        "d: 01000 / @global:010\n"
    )
    prog = parse_program(text)
    assert prog.relative_set() is None
    layout = TagLayout(3, 4)  # i = 2, content 2 bits
    ps = prog.compile(layout, 1)
    assert [str(p) for p in ps] == [
        "00001*1* / 01010000",
        "**11111*, ~1011000* / 01111010",
        "**11011*, 0100111* / 01111100",
        "0101000* / 00000100",
    ]


def test_reference_errors() -> None:
    layout = TagLayout(3, 4)
    with pytest.raises(ConfigError, match="cannot post"):
        parse_program("000 / @2.posted:1\n").compile(layout, 1)
    with pytest.raises(ConfigError, match="cannot post"):
        parse_program("000 / @2>3:1\n").compile(layout, 1)
    with pytest.raises(ConfigError, match=r"<string>:1: reference to robot 7"):
        parse_program("@7.posted:1 / 000\n").compile(layout, 1)
    with pytest.raises(ConfigError, match="content"):
        parse_program("@*>self:111 / 000\n").compile(layout, 1)
    with pytest.raises(ConfigError, match="wider than the system"):
        parse_program("0000000 / 0000000\n").compile(layout, 1)
    with pytest.raises(RuleSyntaxError, match="no '\\*'"):
        parse_program("000 / @*.posted:1\n")
    with pytest.raises(RuleSyntaxError, match="expected a reference"):
        parse_program("@mars:1 / 000\n")
    with pytest.raises(RuleSyntaxError, match="too narrow"):
        parse_program("00 / 01\n")
    with pytest.raises(RuleSyntaxError, match="has 1 bits, expected 3"):
        parse_program("00000 / @global:0\n")


@given(st.integers(2, 40), st.integers(3, 8), st.data())
def test_compiled_program_never_matches_another_robots_messages(r: int, k: int, data: st.DataObject) -> None:
    layout = TagLayout(r, k)
    j = data.draw(st.integers(1, r))
    other = data.draw(st.integers(1, r).filter(lambda x: x != j))
    ps = load_program(CLYDE).compile(layout, j)
    kind = data.draw(st.sampled_from(["external", "internal", "control", "posted-global"]))
    payload = data.draw(st.text("01", min_size=k, max_size=k))
    foreign = layout.encode(other, kind, payload)
    own = layout.encode(j, kind, payload)
    for p in ps:
        for c in p.conditions:
            assert not c.matches(foreign)
        assert layout.decode(p.action).robot == j
    # and the same message in robot j's own segment is seen exactly as the relative program sees it
    rel = load_program(CLYDE).relative_set()
    assert rel is not None
    rel_msg = {"external": "00", "internal": "01", "control": "10", "posted-global": "11"}[kind] + payload[:3]
    for p_abs, p_rel in zip(ps, rel, strict=True):
        tail_zero = payload[3:] == "0" * (k - 3) or all(ch == "*" for ch in p_abs.conditions[0].pattern[-(k - 3) :])
        if tail_zero:
            assert p_abs.conditions[0].matches(own) == p_rel.conditions[0].matches(rel_msg)

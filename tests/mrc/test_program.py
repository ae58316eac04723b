"""Robot-relative programs compiled for any robot."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from conftest import CLYDE, ROOT
from hypothesis import given
from hypothesis import strategies as st

from mrcps import ConfigError, RuleSyntaxError
from mrcps.mrc.commands import Codebook, Command, RobotCommand
from mrcps.mrc.program import load_program, parse_program
from mrcps.mrc.tags import TagLayout


def test_clyde_loads_unchanged_as_a_robot_relative_program() -> None:
    prog = load_program(CLYDE)
    assert prog.payload == 3 and prog.labels[0] == "ignore_humans_and_ducks"
    ps = prog.compile(TagLayout(3, 3), 2, prefix="r2.")
    assert [str(p) for p in ps][:2] == ["1000*0* / 1010001", "1000011 / 1010000"]
    assert ps[0].label == "r2.ignore_humans_and_ducks" and ps.externals == ("1000***",)
    assert prog.relative_set() is not None and len(prog.relative_set()) == 7  # type: ignore[arg-type]


def test_padding_conditions_and_actions_with_zeros() -> None:
    ps = load_program(CLYDE).compile(TagLayout(1, 6), 1)
    assert str(ps.by_label("align_on_rats")) == "10011*000 / 110100000"
    assert ps.externals == ("100***000",)


def test_narrow_condition_does_not_match_the_full_codebooks_right() -> None:
    layout = TagLayout(1, 4)
    book = Codebook.full(payload=4)
    ps = load_program(CLYDE).compile(layout, 1)
    after_halt = ps.by_label("turn_after_halt").conditions[0]  # 10000: the 3-bit program's HALT
    right = layout.encode(1, "control", book.code(RobotCommand(Command.RIGHT)))
    halt = layout.encode(1, "control", book.code(RobotCommand(Command.HALT)))
    assert right == "1100001" and halt == "1100000"
    assert after_halt.matches(halt) and not after_halt.matches(right)
    # and a camera message padded for the wider payload is still seen
    rats = layout.encode_padded(1, "external", "110")
    assert ps.by_label("align_on_rats").conditions[0].matches(rats)


def test_an_action_in_the_external_segment_is_an_error_naming_file_line_and_column(tmp_path: Path) -> None:
    bad = tmp_path / "bad.prs"
    bad.write_text("width 5\nok: 00011 / 10000\nfake_sight: 10000 / 0_0011  # a robot cannot see by itself\n")
    with pytest.raises(RuleSyntaxError, match="external segment") as info:
        load_program(bad)
    err = info.value
    assert (err.path, err.line, err.column) == (str(bad), 3, 21)
    assert "television camera image processor" in str(err)
    # the other segments are fine: internal, control, posted-global, and references
    parse_program("00011 / 01000\n00011 / 10000\n00011 / 11000\n00011 / @self.posted:011\n00011 / @self>0:0\n")


def test_compiling_a_built_program_with_an_external_action_names_file_and_line() -> None:
    good = parse_program("a: 00011 / 10000\n")
    raw = dataclasses.replace(good.productions[0], action="00001", line=7)
    prog = dataclasses.replace(good, productions=(raw,), path="built.prs")
    with pytest.raises(ConfigError, match=r"^built\.prs:7: .*external segment"):
        prog.compile(TagLayout(2, 3), 1)


def test_shipped_programs_and_scenarios_post_nothing_in_an_external_segment() -> None:
    from mrcps.sim.scenario import BUILTIN, load_scenario

    for path in sorted((ROOT / "examples").glob("*.prs")):
        prog = load_program(path)  # raises on an external action
        assert all(not raw.action.startswith("00") for raw in prog.productions)
    for name in BUILTIN:
        for spec in load_scenario(name).system.robots:
            assert all(not raw.action.startswith("00") for raw in spec.program.productions)


def test_compiling_is_linear_in_the_number_of_productions() -> None:
    # each production is compiled on its own: the work is one pass, and the result keeps order
    text = "".join(f"p{i}: 00{i % 8:03b} / 10{(i * 5) % 8:03b}\n" for i in range(4000))
    ps = parse_program(text).compile(TagLayout(300, 6), 123)
    assert len(ps) == 4000 and ps[3999].label == "p3999"


def test_absolute_references() -> None:
    text = (
        "a: @global:1*1 / 01000\n"
        "b: @*.posted:111, ~@2.posted:000 / @self.posted:101\n"
        "c: @*>self:1, 00111 / @self>3:0\n"
        "d: @global:010 / 01000\n"
    )
    prog = parse_program(text)
    assert prog.relative_set() is None
    layout = TagLayout(3, 4)  # i = 2, content 2 bits
    ps = prog.compile(layout, 1)
    assert [str(p) for p in ps] == [
        "00001*10 / 01010000",
        "**111110, ~10110000 / 01111010",
        "**110110, 01001110 / 01111100",
        "00000100 / 01010000",
    ]


def test_reference_errors() -> None:
    layout = TagLayout(3, 4)
    with pytest.raises(ConfigError, match=r"^<string>:1: @2.posted:1: robot 1 may not post \S+ in robot 2's posted"):
        parse_program("000 / @2.posted:1\n").compile(layout, 1)
    with pytest.raises(ConfigError, match=r"robot 1 may not post .* in robot 2's posted-global segment"):
        parse_program("000 / @2>3:1\n").compile(layout, 1)
    with pytest.raises(ConfigError, match=r"<string>:1: reference to robot 7"):
        parse_program("@7.posted:1 / 010\n").compile(layout, 1)
    with pytest.raises(ConfigError, match="content"):
        parse_program("@*>self:111 / 010\n").compile(layout, 1)
    with pytest.raises(ConfigError, match="wider than the system"):
        parse_program("0000000 / 0100000\n").compile(layout, 1)
    with pytest.raises(RuleSyntaxError, match="no '\\*'"):
        parse_program("000 / @*.posted:1\n")
    with pytest.raises(RuleSyntaxError, match="expected a reference"):
        parse_program("@mars:1 / 010\n")
    with pytest.raises(RuleSyntaxError, match="too narrow"):
        parse_program("00 / 01\n")
    with pytest.raises(RuleSyntaxError, match="has 1 bits, expected 3"):
        parse_program("00000, @global:0 / 01000\n")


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
    # and the same message in robot j's own segment is seen exactly as the relative program sees it,
    # when its extra payload bits are the 0 padding (the narrow program's dummy features), else never
    rel = load_program(CLYDE).relative_set()
    assert rel is not None
    rel_msg = {"external": "00", "internal": "01", "control": "10", "posted-global": "11"}[kind] + payload[:3]
    padding = payload[3:] == "0" * (k - 3)
    for p_abs, p_rel in zip(ps, rel, strict=True):
        assert p_abs.conditions[0].matches(own) == (padding and p_rel.conditions[0].matches(rel_msg))


def test_an_addressed_reference_on_a_payload_too_narrow_for_the_addressee_has_the_layouts_wording() -> None:
    from mrcps.mrc.tags import TagLayout

    prog = parse_program("00* / @self>0:0\n")
    with pytest.raises(ConfigError, match=r"<string>:1: addressed messages need a payload of at least 3 bits"):
        prog.compile(TagLayout(4, 1), 1)


def test_a_condition_over_two_of_the_robots_segments_compiles_as_written() -> None:
    """A relative condition's segment bits may hold ``*`` (the GA breeds ``0*…``): it spans the
    robot's external and internal segments, as written (a KeyError once the compiler looked the
    two bits up as one segment's kind)."""
    from mrcps.mrc.tags import TagLayout

    ps = parse_program("0*011 / 10001\n").compile(TagLayout(2, 3), 2)
    assert [c.pattern for p in ps.productions for c in p.conditions] == ["100*011"]

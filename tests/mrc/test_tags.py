"""Tag arithmetic for r = 1..300 robots (paper §3.2)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mrcps import ConfigError, MessageError, WidthError
from mrcps.mrc.tags import KINDS, SECONDARY, TagLayout


@pytest.mark.parametrize("r", range(1, 301))
def test_layout_arithmetic(r: int) -> None:
    layout = TagLayout(r, 5)
    i = math.ceil(math.log2(r + 1))
    assert layout.primary_bits == i and layout.width == i + 2 + 5
    segs = list(layout.segments())
    assert len(segs) == 1 + 4 * r
    assert segs[0].pattern == "0" * (i + 2) + "*****"
    # every segment is disjoint from every other: patterns differ in some fixed tag bit
    tags = {s.pattern[: i + 2] for s in segs}
    assert len(tags) == len(segs)
    last = layout.segment(r, "control")
    assert last.pattern == format(r, f"0{i}b") + "10*****"
    assert layout.decode(layout.encode(r, "control", "10101")).robot == r


def test_papers_mask_examples() -> None:
    layout = TagLayout(3, 4)  # i = 2
    robot3 = layout.segment(3)
    assert (robot3.mask, robot3.value) == (0b11000000, 0b11000000)  # the paper's 00…011 on the primary tag
    ctl3 = layout.segment(3, "control")
    assert format(ctl3.mask, "08b") == "11110000" and format(ctl3.value, "08b") == "11100000"  # …01110
    msgs = [
        layout.encode(3, "control", "0001"),
        layout.encode(3, "external", "0001"),
        layout.encode(2, "control", "0001"),
        layout.encode(None, "global", "0001"),
    ]
    assert robot3.select(msgs) == msgs[:2]
    assert ctl3.select(msgs) == msgs[:1]


@given(st.integers(1, 300), st.integers(1, 40), st.data())
def test_encode_decode_round_trip(r: int, k: int, data: st.DataObject) -> None:
    layout = TagLayout(r, k)
    robot = data.draw(st.integers(1, r))
    kind = data.draw(st.sampled_from(list(SECONDARY)))
    payload = data.draw(st.text("01", min_size=k, max_size=k))
    msg = layout.encode(robot, kind, payload)
    d = layout.decode(msg)
    assert (d.robot, d.kind, d.payload) == (robot, kind, payload)
    assert layout.segment(robot, kind).contains(msg)
    assert sum(s.contains(msg) for s in layout.segments()) == 1
    g = layout.encode(None, "global", payload)
    assert layout.decode(g).kind == "global" and layout.segment().contains(g)


def test_bad_layouts_and_messages() -> None:
    with pytest.raises(ConfigError):
        TagLayout(0, 3)
    with pytest.raises(ConfigError):
        TagLayout(2, 0)
    layout = TagLayout(2, 3)
    with pytest.raises(ConfigError, match="outside"):
        layout.segment(3, "control")
    with pytest.raises(ConfigError, match="unknown segment kind"):
        layout.segment(1, "secret")
    with pytest.raises(WidthError):
        layout.encode(1, "control", "01")
    with pytest.raises(WidthError):
        layout.decode("0101")
    with pytest.raises(MessageError, match="global segment"):
        layout.decode("0001000")
    with pytest.raises(MessageError, match="names no robot"):
        layout.decode("1100000")
    assert set(KINDS) == {"global", *SECONDARY}


def test_addressed_messages() -> None:
    layout = TagLayout(5, 6)  # i = 3, content 3 bits
    msg = layout.addressed(2, 4, "101")
    d = layout.decode(msg)
    assert (d.robot, d.kind, d.addressee, d.payload[3:]) == (2, "posted-global", 4, "101")
    to4 = layout.addressed(None, 4)
    from mrcps.production import Condition

    assert Condition(to4).matches(msg) and not Condition(layout.addressed(None, 3)).matches(msg)
    assert Condition(layout.addressed(2, None)).matches(msg)
    assert layout.decode(layout.addressed(1, 0, "000")).addressee == 0  # broadcast
    with pytest.raises(ConfigError, match="at least 3 bits"):
        TagLayout(5, 2).addressed(1, 2, "")
    with pytest.raises(WidthError):
        layout.addressed(1, 2, "1")


def test_camera_payloads_are_padded_with_zeros() -> None:
    layout = TagLayout(2, 6)
    assert layout.encode_padded(2, "external", "011") == "1000011000"
    with pytest.raises(WidthError):
        layout.encode_padded(2, "external", "0110000")


def test_a_pattern_pads_a_short_payload_with_zeros_in_a_robots_any_robots_or_the_global_segment() -> None:
    layout = TagLayout(3, 4)
    assert layout.pattern(2, "internal", "1*") == "10011*00"
    assert layout.pattern(None, "posted-global", "1") == "**111000"
    assert layout.pattern(None, "global", "") == "00000000"


def test_tag_values_count_every_segment_and_a_robots_are_its_four() -> None:
    layout = TagLayout(3, 4)
    assert layout.tag_count == 16
    assert list(layout.robot_tags(3)) == [12, 13, 14, 15]
    assert [int(layout.tags_of(int(layout.encode(3, kind, "0000"), 2))) for kind in SECONDARY] == [12, 13, 14, 15]


def test_addressed_content_is_padded_and_its_errors_have_one_wording() -> None:
    assert TagLayout(3, 4).pad_content("1") == "10"
    with pytest.raises(ConfigError, match=r"addressed content '111' has 3 bits; the system leaves 2"):
        TagLayout(3, 4).pad_content("111")
    with pytest.raises(ConfigError, match=r"need a payload of at least 2 bits \(the addressee tag\), got 1"):
        TagLayout(3, 1).pad_content("")

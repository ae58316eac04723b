"""Frames of the distributed runtime: binary list and post frames, tag ownership of candidates."""

from __future__ import annotations

import contextlib
import struct
import zlib

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mrcps.mrc.tags import TagLayout
from mrcps.runtime.frames import HEADER, decode_list, decode_post, encode_list, encode_post, parse_post
from mrcps.runtime.protocol import FrameError
from mrcps.selection import Candidate

LAYOUT = TagLayout(robots=3, payload=3)  # primary tag 2 bits: robot 2 is 10, its external segment 1000***
NONCE = "0123456789abcdef"


def post(*candidates: str, step: int = 4, robot: int = 2, system: str = "s", fired: tuple[str, ...] = ()) -> bytes:
    cands = [Candidate(int(c, 2), 0, 1.0, (robot - 1) << 32 | i) for i, c in enumerate(candidates)]
    return encode_post(system, step, robot, NONCE, LAYOUT.width, cands, list(fired))


def parse(payload: bytes) -> object:
    return parse_post(payload, system="s", key_robot=2, expected_step=4, nonce=NONCE, layout=LAYOUT)


def test_a_robot_may_post_in_its_internal_control_and_posted_global_segments() -> None:
    own = [LAYOUT.encode(2, kind, "101") for kind in ("internal", "control", "posted-global")]
    posting = parse(post(*own, fired=("bot2.a", "bot2.é")))
    assert [format(c.message, "07b") for c in posting.candidates] == own  # type: ignore[attr-defined]
    assert posting.fired == ("bot2.a", "bot2.é")  # type: ignore[attr-defined]


def test_a_post_in_the_global_segment_is_refused_it_is_the_supervisors() -> None:
    forged_need = LAYOUT.encode(None, "global", "101")
    with pytest.raises(FrameError, match=r"robot 2 may not post 0000101 in the global segment: only the system"):
        parse(post(LAYOUT.encode(2, "control", "000"), forged_need))


def test_a_post_in_the_robots_own_external_segment_is_refused_with_the_reason() -> None:
    camera = LAYOUT.encode(2, "external", "011")
    assert camera == "1000011"
    with pytest.raises(FrameError, match=r"robot 2 may not post 1000011 in its external segment: only the camera"):
        parse(post(LAYOUT.encode(2, "control", "000"), camera))


def test_another_robots_segments_are_still_refused_as_not_its_own() -> None:
    with pytest.raises(FrameError, match="robot 2 may not post 1100011 in robot 3's external segment: robot 2 writes"):
        parse(post(LAYOUT.encode(3, "external", "011")))


@pytest.mark.parametrize(
    ("payload", "reason"),
    [
        (post(step=3), "stale step 3"),
        (post(step=9), "future step 9"),
        (post(robot=3), "claims to come from robot 3"),
        (post(system="other"), "another system"),
        (post("1111111" + "1"), "not a 7-bit message"),
        (post()[:-1], "checksum mismatch"),
        (post()[:10], "shorter than its 44-byte header"),
        (b"MRCX" + post()[4:], "not a version-2 post frame"),
    ],
)
def test_malformed_post_frames_are_refused(payload: bytes, reason: str) -> None:
    with pytest.raises(FrameError, match=reason):
        parse(payload)


def test_a_frame_whose_header_announces_more_than_it_holds_is_refused() -> None:
    frame = bytearray(post("0000101"))
    struct.pack_into("<I", frame, 36, 1000)  # count
    body = bytes(frame[HEADER.size :])
    struct.pack_into("<I", frame, 40, zlib.crc32(body))
    with pytest.raises(FrameError, match="a post of 1000 candidates needs"):
        parse(bytes(frame))


@given(st.lists(st.integers(0, (1 << 130) - 1), max_size=20), st.integers(-5, 1 << 40))
def test_lists_round_trip_at_any_width(values: list[int], step: int) -> None:
    for width in (7, 64, 130):
        vs = [v & ((1 << width) - 1) for v in values]
        assert decode_list(encode_list("s", step, width, vs), "s", width) == (step, vs)


@given(st.binary(max_size=200))
def test_decoding_frames_is_total(payload: bytes) -> None:
    for decode in (decode_list, decode_post):
        with contextlib.suppress(FrameError):
            decode(payload, "s", 7)


def _first_refusal(cands: list[Candidate], robot: int, layout: TagLayout) -> str | None:
    """The candidate checks one by one, as parse_post wrote them before it used candidate_faults."""
    width = layout.width
    for c in cands:
        bits = format(c.message, f"0{width}b")
        if c.message >> width:
            return f"candidate {c.message:#x} is not a {width}-bit message"
        refused = layout.refusal("robot", robot, c.message)
        if refused is not None:
            return refused
        if c.strength != c.strength or c.strength in (float("inf"), float("-inf")):
            return f"strength of {bits} must be a finite number"
        if not -(2**62) <= c.priority < 2**62:
            return f"priority of {bits} must be an integer in [-2**62, 2**62)"
        if c.order >> 32 != robot - 1:
            return f"candidate {bits} has order {c.order}, not one of robot {robot}'s productions"
    return None


_CANDS = st.lists(
    st.builds(
        Candidate,
        st.integers(0, (1 << 8) - 1),
        st.sampled_from([0, 2**62 - 1, 2**62, -(2**62) - 1, -(2**62)]),
        st.sampled_from([1.0, float("nan"), float("inf")]),
        st.sampled_from([1 << 32, 1 << 32 | 5, 0, 2 << 32]),
    ),
    max_size=6,
)


@given(_CANDS)
def test_a_posts_candidates_are_refused_for_the_first_rule_the_first_bad_one_breaks(cands: list[Candidate]) -> None:
    frame = encode_post("s", 4, 2, NONCE, LAYOUT.width, cands, [])
    want = _first_refusal(decode_post(frame, "s", LAYOUT.width)[3], 2, LAYOUT)
    try:
        parse(frame)
    except FrameError as exc:
        assert str(exc) == want
    else:
        assert want is None

"""Frames of the distributed runtime: tag ownership of posted candidates."""

from __future__ import annotations

from typing import Any

import pytest

from mrcps.mrc.tags import TagLayout
from mrcps.runtime.protocol import FrameError, parse_post

LAYOUT = TagLayout(robots=3, payload=3)  # primary tag 2 bits: robot 2 is 10, its external segment 1000***


def post(*candidates: str) -> dict[str, Any]:
    return {
        "step": 4,
        "robot": 2,
        "nonce": "n",
        "fired": [],
        "candidates": [[c, 0, 1.0, 1 << 32 | i] for i, c in enumerate(candidates)],
    }


def parse(obj: dict[str, Any]) -> Any:
    return parse_post(obj, key_robot=2, expected_step=4, nonce="n", layout=LAYOUT)


def test_a_robot_may_post_in_its_internal_control_posted_global_and_the_global_segment() -> None:
    own = [LAYOUT.encode(2, kind, "101") for kind in ("internal", "control", "posted-global")]
    posting = parse(post(*own, LAYOUT.encode(None, "global", "101")))
    assert [format(c.message, "07b") for c in posting.candidates] == [*own, "0000101"]


def test_a_post_in_the_robots_own_external_segment_is_refused_with_the_reason() -> None:
    camera = LAYOUT.encode(2, "external", "011")
    assert camera == "1000011"
    with pytest.raises(FrameError, match=r"robot 2 may not post 1000011 in its external segment: only the camera"):
        parse(post(LAYOUT.encode(2, "control", "000"), camera))


def test_another_robots_segments_are_still_refused_as_not_its_own() -> None:
    with pytest.raises(FrameError, match="only its own segments and the global one"):
        parse(post(LAYOUT.encode(3, "external", "011")))

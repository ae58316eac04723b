"""World geometry, camera coding and the motion detector."""

from __future__ import annotations

import pytest

from mrcps import ConfigError
from mrcps.sim.camera import camera_payload, decode_image, in_cone
from mrcps.sim.world import FEATURES, Occupants, WorldConfig, angle_diff, bearing


def test_papers_feature_codes() -> None:
    # humans 0000_, ducks 0010_, rats 0011_, elephant 0001_ (after the 00 external prefix)
    assert FEATURES == {"human": (0, 0), "duck": (1, 0), "rat": (1, 1), "elephant": (0, 1)}
    assert decode_image("111") == {"object": "rat", "size": "small", "legs": 4, "range": "far"}
    assert decode_image("010")["object"] == "elephant"


def test_quadrants() -> None:
    cfg = WorldConfig(width=100, height=100, grid=(2, 2))
    assert cfg.quadrant_of(10, 10) == 0 and cfg.quadrant_of(60, 10) == 1 and cfg.quadrant_of(10, 60) == 2
    assert cfg.quadrant_of(100, 100) == 3
    assert cfg.quadrants_overlapped(25, 25, 2) == {0}
    assert cfg.quadrants_overlapped(49, 25, 2) == {0, 1}
    assert cfg.quadrants_overlapped(49, 49, 2) == {0, 1, 2, 3}
    assert cfg.quadrants_overlapped(48, 25, 2) == {0}  # touching the line is not overlapping


def test_camera_sees_the_cone_nearest_first_with_range_bit() -> None:
    cfg = WorldConfig(close_distance=20, vision_range=50, cone_half_angle=45)
    occ = Occupants.from_list(
        [
            ("rat", 60, 50, 0),  # ahead, close
            ("elephant", 90, 60, 0),  # ahead, far
            ("duck", 20, 50, 0),  # behind
            ("human", 50, 95, 0),  # 90 degrees off
            ("human", 99.9, 50, 0),  # ahead, out of range
        ]
    )
    seen = in_cone(45, 50, 0, occ, cfg)
    assert [s.occupant.id for s in seen] == [0, 1]
    assert [camera_payload(s, cfg) for s in seen] == ["110", "011"]
    assert [s.occupant.id for s in in_cone(45, 50, 180, occ, cfg)] == [2]


def test_angles() -> None:
    assert bearing(0, 0, 0, 1) == 90.0 and angle_diff(350, 10) == 20.0 and angle_diff(0, 180) == 180


def test_bad_world_config() -> None:
    with pytest.raises(ConfigError, match="grid"):
        WorldConfig(grid=(0, 2)).check()
    with pytest.raises(ConfigError, match="cone_half_angle"):
        WorldConfig(cone_half_angle=0).check()

"""The one parser of robot ids: out of key expressions, robot references and user names (the
supervisor's parts, the command line and the access rules all go through it)."""

from __future__ import annotations

from pathlib import Path

import pytest

from mrcps.errors import ConfigError
from mrcps.runtime.protocol import MAX_ROBOT_IDS, Keys, robot_ids, robot_of_user
from mrcps.runtime.users import access_rules, check_users, read_users

KEYS = Keys("s")


@pytest.mark.parametrize(
    ("key", "what", "robots", "k"),
    [
        ("mrcps/s/robot/3/post", "robot", None, 3),
        ("mrcps/s/robot/3/post", "robot", 2, None),
        ("mrcps/s/robot/03/post", "robot", None, None),
        ("mrcps/s/robot/+3/post", "robot", None, None),
        ("mrcps/s/robot/0/post", "robot", None, None),
        ("mrcps/s/worker/2/post", "worker", 4, 2),
        ("mrcps/s/worker/2/post", "robot", 4, None),
        ("mrcps/s/alive/4/0123456789abcdef", "alive", 4, 4),
        ("mrcps/s/alive/4/x/y", "alive", 4, None),
        ("mrcps/other/robot/1/post", "robot", None, None),
        ("mrcps/s/robot/1", "robot", None, None),
    ],
)
def test_a_key_names_a_robot_only_in_its_exact_shape_and_canonically(
    key: str, what: str, robots: int | None, k: int | None
) -> None:
    assert KEYS.robot_of(key, what, robots) == k


def test_the_keys_a_robot_publishes_on_name_that_robot() -> None:
    for key in KEYS.published_by(7):
        what = key.split("/")[2]
        assert KEYS.robot_of(key.replace("*", "n"), what) == 7


def test_robot_references_name_ids_singly_by_ranges_or_mixed() -> None:
    assert robot_ids("5") == [5]
    assert robot_ids("1-3,7,9-10") == [1, 2, 3, 7, 9, 10]
    assert len(robot_ids(f"1-{MAX_ROBOT_IDS}")) == MAX_ROBOT_IDS


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("02", "expected robot ids like 3, 1-64 or 1,3,5-8, got '02'"),
        ("3-1", "expected robot ids like 3, 1-64 or 1,3,5-8, got '3-1'"),
        ("1,,2", "expected robot ids like"),
        ("", "expected robot ids like"),
        ("1-3,2", "robot ids repeat in '1-3,2'"),
        (f"1-{MAX_ROBOT_IDS + 1}", "at most 4,096 robots in one process"),
    ],
)
def test_a_reference_that_names_no_robots_canonically_is_refused(text: str, says: str) -> None:
    with pytest.raises(ValueError, match=says):
        robot_ids(text)


def test_a_user_name_is_a_robots_only_when_it_names_one_canonically() -> None:
    assert robot_of_user("robot12") == (True, 12)
    assert robot_of_user("robot0") == robot_of_user("robot007") == (True, None)
    assert robot_of_user("robot+3") == robot_of_user("admin") == robot_of_user("robotx") == (False, None)


def _users(tmp_path: Path, *lines: str) -> str:
    path = tmp_path / "users"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return str(path)


def test_a_users_file_gives_each_robot_user_its_own_keys_and_observers_none(tmp_path: Path) -> None:
    users = read_users(_users(tmp_path, "robot1:a", "robot2:b:c", "observer:o"))
    assert users == {"robot1": "a", "robot2": "b:c", "observer": "o"}
    rules = access_rules(KEYS, users)
    assert rules == {"robot1": KEYS.published_by(1), "robot2": KEYS.published_by(2), "observer": []}
    check_users(users, 2, "users")
    with pytest.raises(ConfigError, match=r"no user for 1 of the 3 robots \(robot3\)"):
        check_users(users, 3, "users")


@pytest.mark.parametrize(
    ("line", "says"),
    [
        ("robot01:x", "write robot1"),
        ("robot0:x", "robots are numbered from 1"),
        ("robot01234567890:x", "a robot id has at most 9 digits"),
        ("no colon", "expected user:password"),
        (" robot1:x", "expected user:password"),
        ("robot1:again", "appears twice"),
    ],
)
def test_a_users_file_line_that_is_not_a_user_is_refused_naming_the_line(tmp_path: Path, line: str, says: str) -> None:
    path = _users(tmp_path, "robot1:a", line)
    with pytest.raises(ConfigError, match=says) as exc:
        read_users(path)
    assert f"{path}:2:" in str(exc.value)

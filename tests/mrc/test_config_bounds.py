"""System TOML files past the limits, with non-finite or absurd values: refused up front, one line."""

from __future__ import annotations

import shutil

import pytest
from conftest import CLYDE

from mrcps.errors import ConfigError, LimitError
from mrcps.mrc.config import load_system, read_system_config

ROBOT = '[[robot]]\nprogram = "clyde.prs"\n'


def write(tmp_path, text: str):  # type: ignore[no-untyped-def]
    shutil.copy(CLYDE, tmp_path / "clyde.prs")
    path = tmp_path / "sys.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "key", "fragment"),
    [
        (ROBOT + "count = 100000\n", "robot[1].count", "robots 100,000 is past the limit of 4,096"),
        (ROBOT + "count = 3000\n" + ROBOT + "count = 3000\n", "robot", "robots 6,000 is past the limit of 4,096"),
        ("[system]\npayload = 100000000\n" + ROBOT, "system.payload", "width 100,000,000 is past the limit"),
        ("[system]\ncapacity = 10000000000\n" + ROBOT, "system.capacity", "past the limit of 1,000,000"),
        ("[system]\nseed = -1\n" + ROBOT, "system.seed", "an integer >= 0"),
        (ROBOT + "epsilon = nan\n", "robot[1].epsilon", "finite number of degrees, got nan"),
        (ROBOT + "epsilon = -inf\n", "robot[1].epsilon", "finite number of degrees, got -inf"),
        (ROBOT + 'count = "x"\n', "robot[1].count", "expected an integer >= 1, got 'x'"),
        (ROBOT + "count = {}\n", "robot[1].count", "expected an integer >= 1, got a table"),
        (ROBOT + "subroutines = 100000000\n", "robot[1].subroutines", "at most 1,024"),
        (ROBOT + 'name = "' + "n" * 100_000 + '"\nprogram = 1\n', None, "not valid TOML"),
        (ROBOT + "count = " + "9" * 5000 + "\n", None, "not valid TOML"),
        ("x = " + "[" * 5000 + "]" * 5000 + "\n", None, "not valid TOML"),
        ('[[robot]]\nprogram = "/dev/zero"\n', "robot[1].program", "not a regular file"),
        ('[[robot]]\nprogram = "' + "p" * 100_000 + '"\n', "robot[1].program", "longer than 4,096"),
    ],
)
def test_bad_values_are_refused_naming_file_and_key(tmp_path, text: str, key: str | None, fragment: str) -> None:  # type: ignore[no-untyped-def]
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_system(path)
    err = info.value
    assert fragment in str(err) and len(str(err)) < 400, str(err)[:500]
    assert err.path == str(path)
    if key is not None:
        assert err.key == key


def test_a_limit_error_names_the_limit(tmp_path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(LimitError) as info:
        read_system_config(write(tmp_path, ROBOT + "count = 5000\n"))
    assert (info.value.limit, info.value.value, info.value.maximum) == ("robots", 5000, 4096)


def test_bom_and_crlf_toml_is_read(tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = write(tmp_path, "")
    path.write_bytes(("\ufeff" + ROBOT + "count = 2\n").replace("\n", "\r\n").encode())
    assert len(load_system(path).specs) == 2

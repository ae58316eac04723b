"""Multi-robot systems from TOML files; errors name the file and key."""

from __future__ import annotations

import shutil

import pytest
from conftest import CLYDE, ROOT

from mrcps import ConfigError
from mrcps.mrc.config import load_system, read_system_config


def write(tmp_path, text: str):  # type: ignore[no-untyped-def]
    shutil.copy(CLYDE, tmp_path / "clyde.prs")
    path = tmp_path / "sys.toml"
    path.write_text(text)
    return path


def test_example_system_loads() -> None:
    mrc = load_system(ROOT / "examples" / "clyde-pair.toml")
    assert [s.name for s in mrc.specs] == ["clyde-watcher1", "clyde-watcher2"]
    assert (mrc.layout.payload, mrc.capacity, mrc.fairness) == (4, 16, True)
    assert len(mrc.codebooks[0]) > 5 and mrc.robots[0].subroutines == 2


def test_options_and_overrides(tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = write(
        tmp_path,
        '[system]\npolicy = "random"\nseed = 4\n[[robot]]\nprogram = "clyde.prs"\n'
        '[[robot]]\nname = "b"\nprogram = "clyde.prs"\ncodebook = {"000" = "HALT"}\n',
    )
    cfg = read_system_config(path)
    assert [r.name for r in cfg.robots] == ["robot1", "b"]
    mrc = cfg.build(policy="strength", capacity=None)
    assert mrc.policy == "strength" and mrc.layout.payload == 3 and len(mrc.codebooks[1]) == 1


@pytest.mark.parametrize(
    ("text", "where"),
    [
        ("[system]\npayload = 0\n[[robot]]\nprogram = 'clyde.prs'\n", "system.payload"),
        ("[system]\ncapacity = 'big'\n[[robot]]\nprogram = 'clyde.prs'\n", "system.capacity"),
        ("[system]\nfairness = 1\n[[robot]]\nprogram = 'clyde.prs'\n", "system.fairness"),
        ("[system]\ncolour = 1\n[[robot]]\nprogram = 'clyde.prs'\n", "system.colour: unknown key"),
        ("[system]\n", "robot: at least one"),
        ("[[robot]]\nname = 'a'\n", "robot[1].program: missing"),
        ("[[robot]]\nprogram = 'nope.prs'\n", "nope.prs:1:1: cannot read the rule file"),
        ("[[robot]]\nprogram = 'clyde.prs'\nspeed = 3\n", "robot[1].speed: unknown key"),
        ("[[robot]]\nprogram = 'clyde.prs'\ncodebook = 'huge'\n", "robot[1].codebook: unknown codebook"),
        ("[[robot]]\nprogram = 'clyde.prs'\ncodebook = {'0000' = 'HALT'}\n", "robot[1].codebook: codebook code"),
        ("[[robot]]\nprogram = 'clyde.prs'\ncount = 0\n", "robot[1].count"),
        ("[[robot]]\nprogram = 'clyde.prs'\nname = 'a b'\n", "robot[1].name"),
        ("[[robot]]\nprogram = 'clyde.prs'\nname='a'\n[[robot]]\nprogram = 'clyde.prs'\nname='a'\n", "used twice"),
        ("[system\n", "not valid TOML"),
        ("[sys]\n", "sys: unknown table"),
        ("[system]\nconflicts = 'vote'\n[[robot]]\nprogram = 'clyde.prs'\n", "conflict resolver"),
    ],
)
def test_errors_name_file_and_key(tmp_path, text: str, where: str) -> None:  # type: ignore[no-untyped-def]
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_system(path)
    assert str(info.value).startswith(str(path)) and where in str(info.value)


def test_program_syntax_error_names_the_program_line(tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = write(tmp_path, "[[robot]]\nprogram = 'bad.prs'\n")
    (tmp_path / "bad.prs").write_text("00000 / 1000\n")
    with pytest.raises(ConfigError, match=r"robot\[1\]\.program: .*bad.prs:1:9: action"):
        load_system(path)

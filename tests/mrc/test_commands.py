"""Codebooks and robot control commands (Table 1, section IV)."""

from __future__ import annotations

import pytest

from mrcps import ConfigError
from mrcps.mrc.commands import EXPERT_COMMANDS, Codebook, Command, RobotCommand


def test_default_codebook_is_section_iv() -> None:
    book = Codebook.default(3)
    assert {code: str(cmd) for code, cmd in book.items()} == {
        "000": "HALT",
        "001": "LEFT",
        "010": "TURN",
        "011": "FAST",
        "100": "ALIGN",
    }
    assert book.command("111") is None
    wide = Codebook.default(6)  # codes padded with 0s at the end, like the program's actions
    assert str(wide.command("100000")) == "ALIGN" and wide.command("100001") is None


def test_full_codebook_covers_all_twelve() -> None:
    book = Codebook.full(5)
    kinds = {cmd.kind for _, cmd in book.items()}
    assert kinds == set(Command) - EXPERT_COMMANDS
    assert len(kinds) == 12
    assert str(book.command("01100")) == "FAST"  # 011, padded with 0s
    assert book.command(book.code(RobotCommand(Command.EXECUTE, 7))) == RobotCommand(Command.EXECUTE, 7)
    executes = [c.n for _, c in book.items() if c.kind is Command.EXECUTE]
    assert executes == list(range(1, 8))


def test_codebook_errors() -> None:
    with pytest.raises(ConfigError, match="expert command"):
        Codebook({"00": "SHOW 1"}, 2)
    with pytest.raises(ConfigError, match="collide"):
        Codebook({"1": "HALT", "10": "TURN"}, 3)
    with pytest.raises(ConfigError, match=r"1\.\.2 bits"):
        Codebook({"101": "HALT"}, 2)
    with pytest.raises(ConfigError, match="unknown robot control command"):
        Codebook({"1": "JUMP"}, 2)
    with pytest.raises(ConfigError, match="at least 4"):
        Codebook.full(3)
    with pytest.raises(ConfigError, match="unknown codebook"):
        Codebook.named("tiny", 4)
    with pytest.raises(ConfigError, match="not in this codebook"):
        Codebook.default(3).code(RobotCommand(Command.GRASP))


def test_command_parsing() -> None:
    assert RobotCommand.parse("execute 3") == RobotCommand(Command.EXECUTE, 3)
    assert RobotCommand.parse("E2") == RobotCommand(Command.EXECUTE, 2)
    assert str(RobotCommand.parse(" halt ")) == "HALT"
    for bad in ("EXECUTE", "HALT 2", "EXECUTE x", "", "EXECUTE 0"):
        with pytest.raises(ConfigError):
            RobotCommand.parse(bad)

"""Segment ownership (paper §3.2): who may write each segment, one table, enforced everywhere.

Issue 21, item 1: a robot program that forges the supervisor's lock messages through
``@global:`` must be refused at compile time, in-process at run time and by the distributed
validator.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT
from hypothesis import given
from hypothesis import strategies as st

from mrcps.errors import ConfigError, RuleSyntaxError
from mrcps.mrc.program import load_program, parse_program
from mrcps.mrc.system import MRCSystem, RobotSpec, refuse_unowned
from mrcps.mrc.tags import SECONDARY, SEGMENT_WRITERS, WRITERS, TagLayout
from mrcps.rulefile import parse_rules
from mrcps.selection import Candidate

CLYDE = ROOT / "examples" / "clyde.prs"
LOCKS = ROOT / "examples" / "locks-4x4.prs"


def test_the_table_names_a_writer_for_every_segment_kind() -> None:
    assert SEGMENT_WRITERS == {
        "global": "supervisor",
        "external": "camera",
        "internal": "robot",
        "control": "robot",
        "posted-global": "robot",
    }
    assert set(SEGMENT_WRITERS.values()) == set(WRITERS)


def _reference(layout: TagLayout, writer: str, robot: int | None, message: int) -> bool:
    """The obvious rule: decode the message's segment and look its writer up in the table."""
    bits = format(message, f"0{layout.width}b")
    if message >> layout.width:
        return False
    owner, secondary = int(bits[: layout.primary_bits], 2), bits[layout.primary_bits : layout.tag_bits]
    if owner == 0:
        return secondary == "00" and SEGMENT_WRITERS["global"] == writer
    if owner > layout.robots:
        return False
    kind = {v: k for k, v in SECONDARY.items()}[secondary]
    return owner == robot and SEGMENT_WRITERS[kind] == writer


@given(st.integers(1, 9), st.integers(1, 6), st.data())
def test_writable_for_many_messages_agrees_with_the_one_message_rule(r: int, k: int, data: st.DataObject) -> None:
    layout = TagLayout(r, k)
    messages = data.draw(st.lists(st.integers(0, (1 << layout.width + 1) - 1), min_size=1, max_size=40))
    writer = data.draw(st.sampled_from(sorted(WRITERS)))
    robots = None if writer == "supervisor" else data.draw(st.lists(st.integers(1, r), min_size=1, max_size=1))[0]
    fast = layout.writable(writer, robots, np.array(messages, dtype=np.uint64)).tolist()
    one = [layout.may_write(writer, robots, m) for m in messages]
    ref = [_reference(layout, writer, robots, m) for m in messages]
    assert fast == one == ref


def test_global_in_a_robot_action_is_refused_naming_file_line_and_column(tmp_path: Path) -> None:
    forge = tmp_path / "forge.prs"
    forge.write_text("width 10\nok: 0000000000 / 1000000000\nforge: ********** / @global:10_01_0000\n")
    with pytest.raises(RuleSyntaxError, match=r"global segment .*only the system supervisor") as info:
        load_program(forge)
    assert (info.value.path, info.value.line, info.value.column) == (str(forge), 3, 21)
    assert "@self.posted:BITS" in str(info.value)  # where a robot's global messages go
    with pytest.raises(RuleSyntaxError, match="global segment"):
        parse_program("00011 / @0>2:01_0000\n")  # the supervisor's addressed form, as an action
    # as a condition @global: reads the supervisor's messages, as the lock productions do
    parse_program("@global:011, @0>self:01 / 10000\n")


def test_the_compiler_asks_the_table_for_every_action() -> None:
    layout = TagLayout(3, 4)
    prog = parse_program("a: 00000 / 01000\nb: 00000 / @2.posted:001\n")
    with pytest.raises(ConfigError, match=r"^<string>:2: @2.posted:001: robot 1 may not post 10110010 in robot 2's"):
        prog.compile(layout, 1)
    assert len(prog.compile(layout, 2)) == 2  # robot 2's own posted-global segment


def test_a_production_set_built_past_the_compiler_is_refused_in_process() -> None:
    layout = TagLayout(2, 6)
    forged_need = "0000" + "10" + "01" + "00"  # the global tag, addressee robot 2, NEED, quadrant 0
    built = parse_rules(f"a.ok: 01******** / 0101000000\na.forge: 01******** / {forged_need}\n")
    with pytest.raises(ConfigError, match=r"production a.forge: robot 1 may not post 0000100100 in the global segment"):
        refuse_unowned(layout, built, np.array([1, 1]))  # what every (re)load of an MRCSystem runs
    refuse_unowned(layout, parse_rules("a.ok: 01******** / 0101000000\n"), np.array([1]))


def test_a_forged_posting_is_refused_in_process_and_nothing_changes() -> None:
    prog = parse_program("a: 00011 / 10000\n")
    mrc = MRCSystem([RobotSpec("a", prog), RobotSpec("b", prog)], payload=6)
    mrc.reset([])
    forged = int("0000" + "10" + "01" + "00", 2)  # the global tag, robot 2, NEED, quadrant 0
    own = int(mrc.layout.encode(1, "internal", "000001"), 2)
    posted = [Candidate(own, 0, 1.0, 0, 0), Candidate(forged, 0, 1.0, 1, 0)]  # both robot 1's (group 0)
    with pytest.raises(
        ConfigError, match="refused the postings of step 1: robot 1 may not post 0000100100 in the global"
    ):
        mrc.step_with([], posted, [(), None])
    assert mrc.step_index == 0
    rec = mrc.step_with([], posted[:1], [(), None])
    assert rec.messages == [format(own, "010b")]


def _scenario(tmp_path: Path, forging: bool) -> Path:
    forge = tmp_path / "forge.prs"
    forge.write_text("width 5\nforge: ***** / @global:100\n")  # GRANT-like message for robot 2
    extra = ', "forge.prs"' if forging else ""
    (tmp_path / "clyde.prs").write_text(CLYDE.read_text())
    (tmp_path / "locks.prs").write_text(LOCKS.read_text())
    toml = tmp_path / "hostile.toml"
    toml.write_text(
        '[scenario]\nname = "hostile"\nsteps = 20\n[world]\nmotion_detector = true\ngrid = [4, 4]\nlocks = true\n'
        "[system]\ncapacity = 64\n"
        f'[[robot]]\nname = "a"\nprogram = ["clyde.prs", "locks.prs"{extra}]\n'
        '[[robot]]\nname = "b"\nprogram = ["clyde.prs", "locks.prs"]\n'
    )
    return toml


@pytest.mark.parametrize("command", ["sim", "check"])
def test_a_forging_program_in_a_scenario_is_refused_by_the_loader(tmp_path: Path, command: str) -> None:
    toml = _scenario(tmp_path, forging=True)
    run = subprocess.run(
        [sys.executable, "-m", "mrcps.cli", command, str(toml)], capture_output=True, text=True, timeout=120
    )
    assert run.returncode == 2
    assert f"{tmp_path / 'forge.prs'}:2:16: an action in the global segment" in run.stderr
    assert run.stderr.count("\n") == 1
    honest = subprocess.run(
        [sys.executable, "-m", "mrcps.cli", "sim", str(_scenario(tmp_path, forging=False)), "--steps", "5"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert honest.returncode == 0, honest.stderr

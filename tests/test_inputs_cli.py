"""Commands over every shipped program, and sizes past the limits refused up front (issue 13)."""

from __future__ import annotations

import pytest
from conftest import ROOT, run_cli

from mrcps.cli import main

PROGRAMS = sorted((ROOT / "examples").glob("*.prs"))


@pytest.mark.parametrize("path", PROGRAMS, ids=lambda p: p.name)
def test_run_reads_every_shipped_program(capsys, path) -> None:  # type: ignore[no-untyped-def]
    code, out, err = run_cli(capsys, "run", str(path), "--steps", "3", "--json")
    assert code == 0 and out.splitlines()[-1].startswith('{"end": ')
    assert err == "" or err.startswith("mrcps run: halted at step 0: ")  # no --init: said on stderr (issue 20)


def test_a_robot_relative_program_runs_as_each_robot_it_names(capsys) -> None:  # type: ignore[no-untyped-def]
    # spotter.prs names no robot: one robot, tag 1, width 1 + 2 + 3; its camera sees a rat (00 111)
    code, out, _ = run_cli(capsys, "run", str(ROOT / "examples" / "spotter.prs"), "--init", "100111", "--steps", "2")
    assert code == 0 and "fired: robot1.keep_sweep robot1.report_rat" in out


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (("tags", "--robots", "10000000", "--payload", "3"), "10000000 is past the limit of 4,096"),
        (("tags", "--robots", "3", "--payload", "99999999"), "is past the limit of 1,024"),
    ],
)
def test_sizes_past_the_limits_are_refused_at_once(capsys, args: tuple[str, ...], fragment: str) -> None:  # type: ignore[no-untyped-def]
    code, out, err = run_cli(capsys, *args)
    assert code == 2 and out == "" and fragment in err and err.count("\n") == 1


def test_run_refuses_a_negative_seed(capsys) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(SystemExit) as info:
        main(["run", str(PROGRAMS[0]), "--seed", "-1", "--policy", "strength"])
    assert info.value.code == 2 and "integer >= 0" in capsys.readouterr().err

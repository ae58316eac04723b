"""Learning on the fleet: a learned set replays, absolute references are never evolved, bad options refused."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mrcps.cli import main
from mrcps.learning.ga import GAParams, Rule, crowding_victim


def test_a_set_learned_on_the_fleet_is_written_and_replayed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    learned = tmp_path / "learned.prs"
    args = ["learn", "fleet", "--episodes", "2", "--episode-steps", "50", "--restarts", "1", "--out", str(learned)]
    assert main([*args, "--json"]) == 0, capsys.readouterr().err
    assert json.loads(capsys.readouterr().out)["out"] == str(learned)
    assert main(["sim", "fleet", "--program", str(learned), "--steps", "40", "--json"]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    metrics = json.loads(out.splitlines()[-1])["metrics"]
    assert sorted(metrics["robots"]) == ["1", "2", "3", "4"]


def test_a_clash_with_a_different_production_is_still_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    prs = tmp_path / "clash.prs"
    prs.write_text("width 5\nlock_q00: 00*** / 10000\n", encoding="utf-8")  # a lock label, another production
    assert main(["sim", "fleet", "--program", str(prs), "--steps", "5"]) == 2
    err = capsys.readouterr().err
    assert "label 'lock_q00' is also used" in err and len(err.splitlines()) == 1


@given(
    negate=st.lists(st.booleans(), min_size=1, max_size=3),
    where=st.integers(0, 2),
    seed=st.integers(0, 2**32 - 1),
)
def test_crowding_never_replaces_a_production_with_an_absolute_reference(
    negate: list[bool], where: int, seed: int
) -> None:
    # one condition (any, negated or not) is an absolute reference: the lock productions' shape
    conds = ["00***" for _ in negate]
    conds[where % len(conds)] = "@0>self:01_0000"
    conds = [("~" if n else "") + c for c, n in zip(conds, negate, strict=True)]
    lock = Rule(conds, "10000", "lock", strength=0.0)
    others = [Rule(["00***"], "10001", f"r{i}", strength=5.0 + i) for i in range(3)]
    child = Rule(["00***"], "10000", "child")
    rng = np.random.default_rng(seed)
    for _ in range(5):
        victim = crowding_victim([lock, *others], child, GAParams(), rng)
        assert victim != 0
    assert lock.absolute and not others[0].absolute


def test_learn_refuses_an_output_in_a_missing_directory_before_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / "nope" / "x.prs"
    with pytest.raises(SystemExit) as exc:
        main(["learn", "fleet", "--episodes", "50", "--out", str(missing)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--out" in err and "does not exist" in err and len(err.splitlines()) == 1
    assert not missing.parent.exists()  # never created


@pytest.mark.parametrize(
    "args",
    [
        ["learn", "clyde", "--episodes", "0"],
        ["learn", "clyde", "--seed", "-1"],
        ["learn", "clyde", "--life-tax", "nan"],
        ["learn", "clyde", "--curve", "curve.gif"],
        ["explain", "clyde", "--steps", "-5"],
        ["explain", "clyde", "--seed", "x"],
    ],
)
def test_learn_and_explain_refuse_bad_options(args: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and args[2] in err

"""Every shipped file works with every command that reads its kind (issue 13, item 3).

Rule files (``examples/*.prs``): ``check``, ``fmt``, ``run``, ``sim --program``, ``learn --from``.
System and scenario files (``examples/**/*.toml``): ``check``, ``run``; scenario files also
``sim``, ``learn`` and ``explain``. Feeds (``examples/*.jsonl``): ``run --feed``. Each command
must finish (``check`` may report problems: exit 1), never refuse the shipped file (exit 2).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import ROOT

from mrcps.cli import main

EXAMPLES = ROOT / "examples"
PROGRAMS = sorted(EXAMPLES.glob("*.prs"))
TOMLS = sorted(EXAMPLES.rglob("*.toml"))
SCENARIOS = sorted((EXAMPLES / "scenarios").glob("*.toml"))
FEEDS = sorted(EXAMPLES.glob("*.jsonl"))
#: the scenario a robot-relative program is written for (the relay's parts, the fleet's locks)
SCENARIO_OF = {"chaser.prs": "relay", "spotter.prs": "relay", "locks-4x4.prs": "fleet"}


def cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def name(path: Path) -> str:
    return path.relative_to(EXAMPLES).as_posix()


def test_the_examples_are_there() -> None:
    assert len(PROGRAMS) >= 5 and len(SCENARIOS) >= 6 and FEEDS and len(TOMLS) > len(SCENARIOS)


#: what ``mrcps run`` says on stderr when a run without --init halts at step 0 (issue 20)
STEP_0 = (
    "mrcps run: halted at step 0: the list is empty at step 0, so no production can fire; "
    "give --init MSG, --feed FEED.jsonl, or run a scenario with mrcps sim\n"
)


@pytest.mark.parametrize("path", PROGRAMS, ids=name)
def test_every_program_is_checked_formatted_and_run(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = cli(capsys, "check", str(path), "--json")
    assert code in (0, 1) and err == "", err
    json.loads(out)
    code, out, err = cli(capsys, "fmt", str(path))
    assert code == 0 and err == "" and out, err
    code, out, err = cli(capsys, "run", str(path), "--steps", "5", "--quiet")
    assert code == 0 and err in ("", STEP_0) and out.startswith("end:"), err  # no --init: step 0 is said


@pytest.mark.parametrize("path", PROGRAMS, ids=name)
def test_every_program_drives_its_scenario_and_seeds_learning(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scenario = SCENARIO_OF.get(path.name, "clyde")
    code, out, err = cli(capsys, "sim", scenario, "--program", str(path), "--steps", "10", "--json")
    assert code == 0 and err == "", err
    assert json.loads(out.splitlines()[-1])["steps"] == 10
    args = ["--episodes", "1", "--episode-steps", "10", "--restarts", "1", "--json"]
    code, out, err = cli(capsys, "learn", scenario, "--from", str(path), *args)
    assert code == 0 and err == "", err


@pytest.mark.parametrize("path", TOMLS, ids=name)
def test_every_toml_is_checked_and_run(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = cli(capsys, "check", str(path), "--json")
    assert code in (0, 1) and err == "", err
    json.loads(out)
    code, out, err = cli(capsys, "run", str(path), "--steps", "5", "--quiet")
    assert code == 0 and err in ("", STEP_0), err


@pytest.mark.parametrize("path", SCENARIOS, ids=name)
def test_every_scenario_is_simulated_learned_and_explained(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = cli(capsys, "sim", str(path), "--steps", "10", "--json")
    assert code == 0 and err == "", err
    args = ["--episodes", "1", "--episode-steps", "10", "--restarts", "1", "--json"]
    code, out, err = cli(capsys, "learn", str(path), *args)
    assert code == 0 and err == "", err
    assert json.loads(out)["episodes"] == 1
    code, out, err = cli(capsys, "explain", str(path), "--steps", "10", "--json")
    assert code == 0 and err == "", err
    assert all("label" in json.loads(line) for line in out.splitlines())


@pytest.mark.parametrize("path", FEEDS, ids=name)
def test_every_feed_is_run(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = cli(capsys, "run", str(EXAMPLES / "clyde.prs"), "--feed", str(path), "--steps", "10", "--json")
    assert code == 0 and err == "", err
    assert json.loads(out.splitlines()[-1])["end"]

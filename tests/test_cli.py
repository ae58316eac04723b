"""The mrcps command line: outputs, exit codes, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import CLYDE, ROOT

from mrcps.cli import main


def run_cli(capsys, *args: str) -> tuple[int, str, str]:  # type: ignore[no-untyped-def]
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_run_clyde_json_matches_the_paper(capsys) -> None:  # type: ignore[no-untyped-def]
    code, out, err = run_cli(capsys, "run", str(CLYDE), "--init", "00011", "--json")
    lines = [json.loads(x) for x in out.splitlines()]
    assert code == 0 and err == ""
    assert lines[0] == {"step": 0, "messages": ["00011"], "fired": [], "dropped": [], "external": ["00011"]}
    assert lines[1]["messages"] == ["10000"] and lines[1]["fired"] == ["halt_far_elephant"]
    assert lines[2]["messages"] == ["10001"] and lines[2]["fired"] == ["turn_after_halt"]
    assert lines[3]["messages"] == []
    assert lines[-1] == {"end": "halt", "step": 3, "period": None, "cycle_start": None}


def test_run_table_and_quiet(capsys) -> None:  # type: ignore[no-untyped-def]
    code, out, _ = run_cli(capsys, "run", str(CLYDE), "--init", "00011")
    assert code == 0 and "step     1  list: 10000  fired: halt_far_elephant" in out
    assert out.splitlines()[-1] == "end: halt at step 3"
    code, out, _ = run_cli(capsys, "run", str(CLYDE), "--init", "00011", "--json", "--quiet")
    assert [json.loads(x) for x in out.splitlines()] == [
        {"end": "halt", "step": 3, "period": None, "cycle_start": None}
    ]


def test_run_with_feed_repeat_capacity_and_policy(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    feed = tmp_path / "f.jsonl"
    feed.write_text('{"step": 0, "messages": ["00111"]}\n{"step": 1, "messages": ["00011", "00101"]}\n')
    code, out, _ = run_cli(capsys, "run", str(CLYDE), "--feed", str(feed), "--repeat-feed", "--steps", "5", "--json")
    lines = [json.loads(x) for x in out.splitlines()]
    assert code == 0 and len(lines) == 7 and lines[-1]["end"] == "max_steps" and lines[-1]["step"] == 5
    assert lines[2]["external"] == ["00111"]  # step 2 replays step 0
    code, out, _ = run_cli(capsys, "run", str(CLYDE), "--feed", str(feed), "--capacity", "1", "--json", "--steps", "2")
    lines = [json.loads(x) for x in out.splitlines()]
    assert lines[1]["messages"] == ["00011"] and lines[1]["dropped"] == ["00101", "10100"]
    code, out, _ = run_cli(
        capsys,
        "run",
        str(CLYDE),
        "--feed",
        str(feed),
        "--capacity",
        "1",
        "--policy",
        "random",
        "--seed",
        "4",
        "--steps",
        "2",
        "--json",
        "--internal-first",
    )
    assert code == 0 and len(json.loads(out.splitlines()[1])["messages"]) == 1


def test_run_cycle_end_line(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    prog = tmp_path / "c.prs"
    prog.write_text("00 / 01\n01 / 10\n10 / 00\n")
    code, out, _ = run_cli(capsys, "run", str(prog), "--init", "00", "--json", "--quiet")
    assert code == 0
    assert json.loads(out) == {"end": "cycle", "step": 3, "period": 3, "cycle_start": 0}


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["run", "missing.prs"], "cannot read the rule file"),
        (["run", str(CLYDE), "--init", "0001"], "--init"),
        (["run", str(CLYDE), "--init", "00x11"], "not a bit string"),
        (["run", str(CLYDE), "--repeat-feed"], "--repeat-feed needs --feed"),
        (["run", str(CLYDE), "--feed", "nope.jsonl"], "cannot read the feed"),
    ],
)
def test_bad_input_is_one_line_exit_2(capsys, args: list[str], fragment: str) -> None:  # type: ignore[no-untyped-def]
    code, out, err = run_cli(capsys, *args)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("mrcps: error: ") and fragment in err


def test_syntax_error_as_a_real_process(tmp_path) -> None:  # type: ignore[no-untyped-def]
    prog = tmp_path / "bad.prs"
    prog.write_text("ok: 00011 / 10000\n0011* / 1*100\n")
    proc = subprocess.run(
        [sys.executable, "-m", "mrcps.cli", "run", str(prog)], capture_output=True, text=True, cwd=ROOT, check=False
    )
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip().startswith(f"mrcps: error: {prog}:2:10: '*' (pass-through)")
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1


def test_usage_errors_exit_2(capsys) -> None:  # type: ignore[no-untyped-def]
    for args in (["run", str(CLYDE), "--steps", "-3"], ["run", str(CLYDE), "--policy", "loud"], ["frobnicate"]):
        with pytest.raises(SystemExit) as info:
            main(args)
        assert info.value.code == 2
    capsys.readouterr()


def test_check_fmt_expand(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    code, out, _ = run_cli(capsys, "check", str(CLYDE))
    # not a cover and contradictory commands: notes, exit 0 (issue 20; issue 13 made them fail)
    assert (
        code == 0 and "note[not-covered]" in out and "7 productions, width 5: 0 errors, 0 warnings, 8 notes: ok" in out
    )
    code, out, _ = run_cli(capsys, "check", str(CLYDE), "--json")
    report = json.loads(out)
    assert report["ok"] and report["covers"] is False and len(report["uncovered_witness"]) == 5
    dup = tmp_path / "dup.prs"
    dup.write_text("a: 1* / 01\nb: 1* / 01\nc: 00 / 11\n")
    code, out, _ = run_cli(capsys, "check", str(dup), "--external", "1*", "--strict")
    assert code == 1 and "warning[duplicate-productions]: a, b" in out and "warning[never-fires]: c never fires" in out
    code, out, _ = run_cli(capsys, "fmt", str(CLYDE))
    assert code == 0 and out == CLYDE.read_text()  # canonical already, comments kept
    pt = tmp_path / "pt.prs"
    pt.write_text("x: 01*11 / 11*10\n")
    code, out, _ = run_cli(capsys, "expand", str(pt))
    assert out == "width 5\nx.0: 01011 / 11010\nx.1: 01111 / 11110\n"


def test_tags_json_layout(capsys) -> None:  # type: ignore[no-untyped-def]
    code, out, _ = run_cli(capsys, "tags", "--robots", "3", "--payload", "2", "--json")
    layout = json.loads(out)
    assert code == 0
    assert {k: layout[k] for k in ("robots", "primary_bits", "secondary_bits", "payload_bits", "width")} == {
        "robots": 3,
        "primary_bits": 2,
        "secondary_bits": 2,
        "payload_bits": 2,
        "width": 6,
    }
    assert layout["segments"][0] == {"name": "global", "robot": None, "kind": "global", "pattern": "0000**"}
    assert layout["segments"][4] == {
        "name": "robot1.posted-global",
        "robot": 1,
        "kind": "posted-global",
        "pattern": "0111**",
    }
    assert len(layout["segments"]) == 13
    code, out, _ = run_cli(capsys, "tags", "--robots", "3", "--payload", "2")
    assert "robot3.control" in out and "1110**" in out


def test_tags_bad_arguments_exit_2(capsys) -> None:  # type: ignore[no-untyped-def]
    for robots in ("0", "x"):
        with pytest.raises(SystemExit) as info:
            main(["tags", "--robots", robots, "--payload", "3"])
        assert info.value.code == 2
        out, err = capsys.readouterr()
        assert out == "" and err.count("\n") == 1 and "--robots: expected an integer" in err


def test_run_accepts_a_multi_robot_toml(capsys) -> None:  # type: ignore[no-untyped-def]
    toml = str(ROOT / "examples" / "clyde-pair.toml")
    code, out, _ = run_cli(capsys, "run", toml, "--init", "01000110", "--init", "10001110", "--json")
    lines = [json.loads(x) for x in out.splitlines()]
    assert code == 0 and lines[-1]["end"] == "halt"
    step1 = lines[1]
    assert step1["robots"]["1"]["commands"] == ["HALT"] and step1["robots"]["1"]["name"] == "clyde-watcher1"
    assert step1["robots"]["2"]["fired"] == ["clyde-watcher2.align_on_rats"]
    assert step1["robots"]["2"]["refused"][0]["command"] == "ALIGN"
    code, out, _ = run_cli(capsys, "run", toml, "--init", "01000110")
    assert code == 0 and "clyde-watcher1: commands HALT" in out
    code, _, err = run_cli(capsys, "run", toml, "--init", "0100011")
    assert code == 2 and "--init" in err and "expected 8" in err


def test_check_reports_contradictory_commands(capsys) -> None:  # type: ignore[no-untyped-def]
    code, out, _ = run_cli(capsys, "check", str(CLYDE))
    assert "note[contradictory-commands]: halt_far_elephant (HALT) and chase_rats (FAST)" in out
    code, out, _ = run_cli(capsys, "check", str(ROOT / "examples" / "clyde-pair.toml"), "--json")
    reports = json.loads(out)
    assert code == 0 and [r["robot"] for r in reports] == ["clyde-watcher1", "clyde-watcher2"]
    pairs = {(c["first_command"], c["second_command"]) for c in reports[0]["contradictory_commands"]}
    assert ("TURN", "ALIGN") in pairs and ("HALT", "FAST") in pairs


def test_run_says_on_stderr_why_it_halts_at_step_0(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    # issue 20: without --init the list is empty at step 0 and the run used to halt silently
    toml = str(ROOT / "examples" / "clyde-pair.toml")
    code, out, err = run_cli(capsys, "run", toml)
    assert code == 0 and out.splitlines()[-1] == "end: halt at step 0"  # stdout: the trace only
    assert err.count("\n") == 1 and "halted at step 0: the list is empty at step 0" in err
    assert "--init" in err and "--feed" in err and "mrcps sim" in err
    feed = tmp_path / "silent.jsonl"
    feed.write_text('{"step": 0, "messages": []}\n')
    code, out, err = run_cli(capsys, "run", str(CLYDE), "--feed", str(feed), "--json")
    assert code == 0 and json.loads(out.splitlines()[-1])["step"] == 0 and "the feed posts nothing at step 0" in err
    code, out, err = run_cli(capsys, "run", toml, "--init", "01000110")  # a list at step 0: nothing to say
    assert code == 0 and err == ""

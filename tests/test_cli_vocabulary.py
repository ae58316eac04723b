"""One command-line vocabulary and one error boundary (issue 13, items 5 and 6)."""

from __future__ import annotations

import argparse
import json
import os
import shlex
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from conftest import ROOT

from mrcps.cli import EXAMPLES, build_parser, main
from mrcps.cli_support import output_path, seconds, seed

#: the subcommands whose parsers this module checks option by option (supervisor, robot and xcs
#: take the same validators from mrcps.cli_support in their own modules)
MINE = ("run", "check", "tags", "fmt", "expand", "bench", "sim", "compare", "learn", "explain")


def subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def refused(args: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """Parse ``args``: they must be refused with exit 2 and one line on stderr, nothing on stdout."""
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.splitlines()) == 1, err
    return err


def test_every_subcommand_has_a_description_and_an_example() -> None:
    for name, p in subparsers().items():
        assert p.description and "\n" not in p.description, name
        assert p.epilog and name in EXAMPLES and EXAMPLES[name] in p.epilog, name
        assert p.format_help().rstrip().endswith(EXAMPLES[name]), name
        # the example is a valid command line
        argv = shlex.split(EXAMPLES[name])
        assert argv[:2] == ["mrcps", name]
        build_parser().parse_args(argv[1:])


def test_every_option_has_help_text() -> None:
    for name in MINE:
        for action in subparsers()[name]._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            assert action.help, f"mrcps {name} {'/'.join(action.option_strings) or action.dest}: no help"


@pytest.mark.parametrize("name", ["run", "sim", "learn", "explain"])
@pytest.mark.parametrize("value", ["-1", "1.5", "x", "9" * 5000])
def test_seed_is_an_integer_at_least_zero_everywhere(name: str, value: str, capsys: pytest.CaptureFixture[str]) -> None:
    target = {"run": str(ROOT / "examples" / "clyde.prs")}.get(name, "clyde")
    err = refused([name, target, "--seed", value, "--policy", "strength"][: 4 if name != "run" else 6], capsys)
    assert "--seed" in err and "expected an integer" in err


@pytest.mark.parametrize("name", ["run", "sim", "explain", "compare"])
def test_steps_is_an_integer_at_least_zero_everywhere(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    target = str(ROOT / "examples" / "clyde.prs") if name == "run" else "clyde"
    assert "--steps" in refused([name, target, "--steps", "-1"], capsys)


def test_the_seed_help_and_default_are_the_same() -> None:
    parsers = subparsers()
    for name in ("run", "sim", "learn", "explain"):
        seed_action = next(a for a in parsers[name]._actions if "--seed" in a.option_strings)
        assert seed_action.type is seed and "integer >= 0" in (seed_action.help or ""), name
        assert seed_action.default in (None, 0), name


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["sim", "clyde", "--render", "/missing/dir/x.gif"], "does not exist"),
        (["sim", "clyde", "--render", "out.mp4"], "unsupported file type"),
        (["sim", "clyde", "--plot", "/missing/p.png"], "does not exist"),
        (["sim", "clyde", "--trace", "/missing/t.jsonl"], "does not exist"),
        (["sim", "clyde", "--out-dir", "/missing", "--show", "1@2"], "not an existing directory"),
        (["tags", "--robots", "10000000", "--payload", "3"], "MAX_ROBOTS"),
        (["tags", "--robots", "4", "--payload", "99999999"], "MAX_WIDTH"),
        (["bench", "--seconds", "nan"], "finite"),
        (["bench", "--seconds", "0"], "seconds > 0"),
        (["compare", "clyde", "--seeds", "0"], ">= 1"),
        (["run", "x.prs", "--capacity", "0"], ">= 1"),
        (["sim", "clyde", "--program", "/dev/zero"], "not a regular file"),
        (["learn", "clyde", "--from", "/missing/x.prs"], "cannot read"),
        (["explain", "clyde", "--program", "/"], "not a regular file"),
    ],
)
def test_bad_options_are_refused_before_the_run(
    args: list[str], fragment: str, capsys: pytest.CaptureFixture[str]
) -> None:
    err = refused(args, capsys)
    assert fragment in err and err.startswith(f"mrcps {args[0]}: error: ")
    assert not Path("/missing").exists()  # a missing directory is never created


def test_the_shared_validators() -> None:
    assert seed("0") == 0 and seconds("2.5") == 2.5
    write = output_path(".gif")
    assert write("x.GIF") == "x.GIF"
    for bad in ("-1", "nan"):
        with pytest.raises(argparse.ArgumentTypeError):
            (seconds if bad == "nan" else seed)(bad)
    with pytest.raises(argparse.ArgumentTypeError, match="unsupported"):
        write("x.mp4")


def test_the_limits_are_accepted(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["tags", "--robots", "4096", "--payload", "3", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["robots"] == 4096


def test_an_os_error_is_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # the scenario's program cannot be read: a project error naming the file, exit 2
    assert main(["sim", str(tmp_path / "none.toml")]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "none.toml" in err


def test_a_missing_extra_names_the_pip_install(tmp_path: Path) -> None:
    code = (
        "import sys; sys.modules['zenoh'] = None\n"
        "from mrcps.cli import main\n"
        "sys.exit(main(['supervisor', 'clyde', '--listen', 'tcp/127.0.0.1:7999', '--steps', '1']))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("mrcps: error: ")
    assert "pip install 'mrcps[distributed]'" in lines[0]


def test_ctrl_c_prints_the_metrics_so_far_and_exits_130(tmp_path: Path) -> None:
    trace = tmp_path / "t.jsonl"
    cmd = [sys.executable, "-m", "mrcps.cli", "sim", "fleet", "--steps", "1000000", "--json", "--trace", str(trace)]

    def started() -> None:
        for _ in range(600):  # the run has started once its trace has a few steps
            if trace.exists() and trace.stat().st_size > 20_000:
                break
            time.sleep(0.1)

    code, out, err = _interrupted(cmd, tmp_path, started)
    assert code == 130, err
    last = json.loads(out.splitlines()[-1])
    assert last["scenario"] == "fleet" and 0 < last["steps"] < 1000000
    assert sorted(last["metrics"]["robots"]) == ["1", "2", "3", "4"]
    assert "Traceback" not in err and err.splitlines() == ["mrcps sim: interrupted"]


def test_ctrl_c_in_compare_prints_the_seeds_done_so_far(tmp_path: Path) -> None:
    """compare fleet over 50 seeds of 300 steps, interrupted after some: exit 130 and a line for
    the seeds done, with their count."""
    cmd = [sys.executable, "-m", "mrcps.cli", "compare", "fleet", "--seeds", "50", "--steps", "300", "--json"]
    # after the set-up and a few seeds (one takes well under a second)
    code, out, err = _interrupted(cmd, tmp_path, lambda: time.sleep(10))
    assert code == 130, err
    lines = [json.loads(x) for x in out.splitlines()]
    assert len(lines) == 1 and "Traceback" not in err
    assert lines[0]["scenario"] == "fleet" and 1 <= lines[0]["seeds"] < 50
    assert set(lines[0]["mean"]) == set(lines[0]["std"])


def _interrupted(cmd: list[str], cwd: Path, wait: Callable[[], None]) -> tuple[int, str, str]:
    """Run ``cmd``, send it Ctrl-C (SIGINT) once ``wait`` returns: its exit code, stdout, stderr."""
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=cwd,
        # a shell's background job ignores SIGINT, and the child would inherit that: Ctrl-C's default
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        wait()
        os.kill(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    return proc.returncode, out, err

"""``mrcps sim`` and ``mrcps compare`` as a user runs them."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT

from mrcps.cli import main


def cli(capsys, *args: str) -> tuple[int, str, str]:  # type: ignore[no-untyped-def]
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_sim_json_last_line(capsys) -> None:  # type: ignore[no-untyped-def]
    code, out, err = cli(capsys, "sim", "fleet", "--steps", "60", "--seed", "5", "--json")
    last = json.loads(out.splitlines()[-1])
    assert code == 0 and err == ""
    assert (last["scenario"], last["steps"], last["seed"]) == ("fleet", 60, 5)
    metrics = last["metrics"]
    for key in (
        "rats_caught",
        "rats_grasped",
        "steps_near_elephant",
        "elephant_contacts",
        "robot_collisions",
        "commands_refused",
        "conflicts",
    ):
        assert key in metrics and all(key in r for r in metrics["robots"].values())
    assert sorted(metrics["robots"]) == ["1", "2", "3", "4"]


def test_sim_is_reproducible(capsys) -> None:  # type: ignore[no-untyped-def]
    a = cli(capsys, "sim", "relay", "--steps", "80", "--seed", "2", "--json")[1]
    b = cli(capsys, "sim", "relay", "--steps", "80", "--seed", "2", "--json")[1]
    assert a == b


def test_image_show_render_plot_trace(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    gif, png, trace = tmp_path / "run.gif", tmp_path / "traj.png", tmp_path / "t.jsonl"
    code, out, _ = cli(
        capsys,
        "sim",
        "clyde",
        "--steps",
        "40",
        "--json",
        "--image",
        "1@3",
        "--show",
        "1@4",
        "--render",
        str(gif),
        "--plot",
        str(png),
        "--trace",
        str(trace),
        "--out-dir",
        str(tmp_path),
    )
    lines = [json.loads(x) for x in out.splitlines()]
    assert code == 0
    image = next(x for x in lines if "image" in x)
    assert image["image"] == 1 and image["step"] == 3
    for m in image["messages"]:
        assert m["object"] in ("human", "duck", "rat", "elephant") and m["range"] in ("close", "far")
    show = next(x for x in lines if "show" in x)
    assert Path(show["png"]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert gif.read_bytes()[:6] == b"GIF89a" and png.read_bytes()[:4] == b"\x89PNG"
    head, *records = [json.loads(x) for x in trace.read_text().splitlines()]
    assert "step" not in head and head["scenario"] == "clyde"
    assert [r["step"] for r in records] == list(range(41)) and "world" in records[0] and "robots" in records[0]


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["sim", "nowhere"], "unknown scenario"),
        (["sim", "clyde", "--image", "2@3"], "robots 1..1"),
        (["sim", "clyde", "--trace", "/nonexistent/dir/t.jsonl", "--steps", "1"], "--trace: cannot write"),
        (["compare", "clyde", "--seeds", "0"], "--seeds"),
    ],
)
def test_bad_arguments_exit_2(capsys, args: list[str], fragment: str) -> None:  # type: ignore[no-untyped-def]
    code, _out, err = cli(capsys, *args)
    assert code == 2 and err.count("\n") == 1 and fragment in err


def test_bad_robot_at_step_syntax(capsys) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(SystemExit) as info:
        main(["sim", "clyde", "--show", "one@two"])
    assert info.value.code == 2
    capsys.readouterr()


def test_scenario_file_errors_name_file_and_key(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    bad = tmp_path / "s.toml"
    bad.write_text(f'[world]\ngrid = [2]\n[[robot]]\nprogram = "{ROOT / "examples" / "clyde.prs"}"\n')
    code, _, err = cli(capsys, "sim", str(bad))
    assert code == 2 and f"{bad}: world.grid" in err
    bad.write_text('[world]\nspeed = 2\n[[robot]]\ncontroller = "random"\n')
    code, _, err = cli(capsys, "sim", str(bad))
    assert code == 2 and "world.speed: unknown key" in err


def test_no_progress_bar_when_stderr_is_not_a_terminal() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "mrcps.cli", "sim", "clyde", "--steps", "50", "--json"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=False,
    )
    assert proc.returncode == 0 and proc.stderr == ""
    assert json.loads(proc.stdout.splitlines()[-1])["steps"] == 50


def test_compare_json(capsys) -> None:  # type: ignore[no-untyped-def]
    code, out, _ = cli(capsys, "compare", "clyde", "clyde-random", "--seeds", "2", "--steps", "50", "--json")
    rows = [json.loads(x) for x in out.splitlines()]
    assert code == 0 and [r["scenario"] for r in rows] == ["clyde", "clyde-random"]
    assert rows[0]["seeds"] == 2 and "rats_caught" in rows[0]["mean"] and "rats_caught" in rows[0]["std"]


def test_image_reports_what_reached_the_list_and_apart_what_was_dropped() -> None:
    from mrcps.sim.cli import image_report
    from mrcps.sim.scenario import load_scenario
    from mrcps.sim.simulation import Simulation

    sim = Simulation(load_scenario("fleet"), seed=2, capacity=12)  # camera messages are dropped
    dropped_seen = 0
    for record in sim.run(60):
        for robot in range(1, sim.n + 1):
            report = image_report(sim, record, robot)
            posted = {m for m, _ in sim.camera_log[robot]}
            assert {m["message"] for m in report["messages"]} == posted & set(record.messages)
            assert {m["message"] for m in report["dropped"]} == posted & set(record.dropped)
            assert sum(m["objects"] for m in report["messages"] + report["dropped"]) == len(sim.camera_log[robot])
            dropped_seen += len(report["dropped"])
    assert dropped_seen > 0


def test_the_papers_robot_sees_the_papers_five_bits_behind_a_one_bit_tag(capsys) -> None:  # type: ignore[no-untyped-def]
    code, out, _ = cli(capsys, "sim", "clyde", "--steps", "30", "--json", *[f"--image=1@{t}" for t in range(31)])
    images = [json.loads(x) for x in out.splitlines() if '"image"' in x]
    messages = {m["message"] for x in images for m in x["messages"]}
    assert code == 0 and messages
    # the robot tag 1, then the paper's 00 (external) and size, legs, range: no dummy payload bits
    assert all(len(m) == 6 and m.startswith("100") for m in messages)
    paper = {"human": "0000", "duck": "0010", "rat": "0011", "elephant": "0001"}
    for x in images:
        for m in x["messages"]:
            assert m["message"][1:5] == paper[m["object"]]

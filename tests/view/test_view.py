"""mrcps view without a browser: frames, decoding, the HTTP API, bad input, and a supervisor's list over Zenoh."""

from __future__ import annotations

import json
import socket
import time
import urllib.error
import urllib.request
import zlib
from pathlib import Path
from typing import Any

import pytest

from mrcps.cli import main
from mrcps.sim.scenario import load_scenario
from mrcps.sim.simulation import Simulation
from mrcps.sim.tracefile import step_line
from mrcps.view.frames import frame_from_trace, frame_of, frame_of_list
from tests.view.conftest import serving, trace_lines


def _get(url: str) -> Any:
    with urllib.request.urlopen(url, timeout=30) as r:
        return json.loads(r.read())


def test_a_frame_is_the_trace_step_line_and_a_bare_list_is_decoded_by_the_scenario() -> None:
    sim = Simulation(load_scenario("clyde"))
    twin = Simulation(load_scenario("clyde"))
    for record, other in zip(sim.run(5), twin.run(5), strict=True):
        assert frame_of(sim, record) == step_line(twin, other)
    frame = frame_of_list(3, ["110011", "100001"], twin)
    assert frame["messages"] == ["100001", "110011"] and frame["list"][1]["meaning"] == "FAST"
    legacy = frame_from_trace({"step": 2, "messages": ["110011"], "world": {"2": [3.0, 4.0], "1": [1.0, 2.0]}}, twin)
    assert [(r["robot"], r["x"]) for r in legacy["world"]["robots"]] == [(1, 1.0), (2, 3.0)]
    assert legacy["list"][0]["segment"] == "robot1.control"


def test_the_api_serves_every_frame_of_a_trace(tmp_path: Path) -> None:
    trace = tmp_path / "fleet.jsonl"
    assert main(["sim", "fleet", "--steps", "20", "--trace", str(trace)]) == 0
    lines = trace_lines(trace)
    with serving(str(trace), "--scenario", "fleet", log=tmp_path / "view.log") as url:
        header = _get(url + "api/header")
        assert header["robots"] == 4 and header["source"] == "trace" and header["arena"]["grid"] == [4, 4]
        summaries = _get(url + "api/steps")
        assert [s["step"] for s in summaries] == list(range(21))
        assert [s["metrics"]["payoff"] for s in summaries] == [x["metrics"]["payoff"] for x in lines]
        for x in lines[::7]:
            assert _get(url + f"api/frame?step={x['step']}") == x
        request = urllib.request.Request(url + "api/frame?step=3", headers={"Accept-Encoding": "deflate"})
        with urllib.request.urlopen(request, timeout=30) as r:
            assert r.headers["Content-Encoding"] == "deflate" and json.loads(zlib.decompress(r.read())) == lines[3]
        with pytest.raises(urllib.error.HTTPError, match="404"):
            urllib.request.urlopen(url + "api/frame?step=99", timeout=30)
        with urllib.request.urlopen(url + "api/events?from=19", timeout=30) as r:
            events = r.read().decode()  # the source is done: the stream ends
        assert events.count("event: step") == 2 and events.endswith("event: done\ndata: {}\n\n")
        with urllib.request.urlopen(url, timeout=30) as r:
            page = r.read().decode()
        assert 'id="list"' in page and 'src="/static/view.js"' in page and "http" not in page.replace(url, "")
        with pytest.raises(urllib.error.HTTPError, match="404"):
            urllib.request.urlopen(url + "static/missing.js", timeout=30)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        ([], "give a SCENARIO or a TRACE, or --connect ENDPOINT"),
        (["clyde", "--port", "70000"], "--port must be in 0..65535"),
        (["--connect", "tcp/10.0.0.1:7447"], "only loopback endpoints"),
        (["no-such-scenario"], "no-such-scenario"),
        (["missing.jsonl"], "trace missing.jsonl: no such file"),
    ],
)
def test_bad_input_is_one_line(argv: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["view", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_a_bad_trace_line_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    trace = tmp_path / "bad.jsonl"
    trace.write_text('{"step": 0, "messages": []}\n{"step": 1, "messages": [\n')
    assert main(["view", str(trace)]) == 2
    assert f"{trace}:2: not JSON" in capsys.readouterr().err


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.network
def test_connect_shows_the_lists_a_supervisor_publishes(tmp_path: Path) -> None:
    from mrcps.runtime.frames import encode_list
    from mrcps.runtime.protocol import Keys
    from mrcps.runtime.session import supervisor_frame
    from mrcps.runtime.zenoh_transport import ZenohTransport

    port = _free_port()
    publisher = ZenohTransport([f"tcp/127.0.0.1:{port}"])
    keys, width = Keys("demo"), 6
    lists = {1: ["100001", "110011"], 2: ["100110"]}
    try:
        with serving("--connect", f"tcp/127.0.0.1:{port}", "--scenario", "clyde", log=tmp_path / "view.log") as url:
            deadline = time.monotonic() + 60
            seen: list[dict[str, Any]] = []
            while time.monotonic() < deadline and len(seen) < 2:
                for step, msgs in lists.items():  # published again until the viewer's subscription is up
                    body = encode_list(keys.system, step, width, [int(m, 2) for m in msgs])
                    publisher.put(keys.list, supervisor_frame({1: b"k" * 32}, keys.list, body))
                time.sleep(0.2)
                seen = _get(url + "api/steps")
            frames = [_get(url + f"api/frame?step={s['step']}") for s in seen]
            assert [(f["step"], f["messages"]) for f in frames] == sorted(lists.items())
            assert frames[0]["list"][1]["meaning"] == "FAST"
            assert _get(url + "api/header")["robots"] == 1
    finally:
        publisher.close()


@pytest.mark.network
@pytest.mark.slow
def test_connect_follows_a_real_supervisor_s_run(tmp_path: Path) -> None:
    import subprocess
    import sys

    port = _free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    trace = tmp_path / "sup.jsonl"
    run = ["--system", "vw", "--steps", "40", "--step-timeout", "15000", "--trace", str(trace)]
    mrcps = [sys.executable, "-m", "mrcps.cli"]
    with (tmp_path / "sup.err").open("wb") as err:
        sup = subprocess.Popen(
            [*mrcps, "supervisor", "clyde", "--listen", endpoint, *run], stdout=subprocess.DEVNULL, stderr=err
        )
    robot = None
    try:
        with serving("--connect", endpoint, "--system", "vw", "--scenario", "clyde", log=tmp_path / "view.log") as url:
            with (tmp_path / "robot.err").open("wb") as err:
                robot = subprocess.Popen(
                    [*mrcps, "robot", "--id", "1", "--connect", endpoint, "--system", "vw"], stderr=err
                )
            assert sup.wait(120) == 0, (tmp_path / "sup.err").read_text()
            lines = {x["step"]: x for x in trace_lines(trace)}
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline and len(_get(url + "api/steps")) < 40:
                time.sleep(0.2)
            seen = _get(url + "api/steps")
            assert len(seen) >= 30  # all lists published once the viewer was subscribed
            for s in seen[:: max(1, len(seen) // 8)]:
                frame = _get(url + f"api/frame?step={s['step']}")
                assert frame["messages"] == lines[s["step"]]["messages"]
                assert frame["list"] == lines[s["step"]]["list"]
    finally:
        for p in (sup, robot):
            if p is not None and p.poll() is None:
                p.terminate()
                p.wait(30)

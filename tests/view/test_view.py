"""mrcps view without a browser: frames, decoding, the HTTP API, bad input, and a supervisor's list over Zenoh."""

from __future__ import annotations

import json
import socket
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mrcps.cli import main
from mrcps.sim.locks import GRANT, NEED
from mrcps.sim.scenario import load_scenario
from mrcps.sim.simulation import Simulation
from mrcps.view.frames import Decoder, frame_of
from tests.view.conftest import serving, trace_lines


def _get(url: str) -> Any:
    with urllib.request.urlopen(url, timeout=30) as r:
        return json.loads(r.read())


def test_a_frame_keeps_the_trace_line_and_decodes_every_message() -> None:
    sim = Simulation(load_scenario("clyde"))
    decoder = Decoder.of(sim)
    book = {code: str(cmd) for code, cmd in sim.mrc.codebooks[0].items()}
    for record in sim.run(25):
        line, frame = sim.trace_line(record), frame_of(sim, record, decoder)
        for key in ("step", "messages", "fired", "dropped", "external"):
            assert frame[key] == line[key]
        assert [r[:2] for r in frame["world"]["robots"]] == list(line["world"].values())
        assert len(frame["world"]["occupants"]) == len(sim.occupants)
        for bits, d in zip(frame["messages"], frame["decoded"], strict=True):
            assert sim.layout.decode(bits).kind == d["kind"]
            if d["kind"] == "control":
                assert d["meaning"] == book[d["payload"]]
            if d["kind"] == "external":
                assert d["meaning"].startswith("camera: ")


def test_the_supervisor_s_lock_notices_are_decoded() -> None:
    sim = Simulation(load_scenario("fleet"))
    decoder = Decoder.of(sim)
    need, grant = sim.codec.encode(np.array([2, 3]), np.array([NEED, GRANT]), np.array([5, 1])).tolist()
    width = sim.layout.width
    assert decoder.decode(format(need, f"0{width}b"))["meaning"] == "supervisor to robot 2: NEED quadrant 5"
    assert decoder.decode(format(grant, f"0{width}b"))["meaning"] == "supervisor to robot 3: GRANT quadrant 1"
    assert decoder.decode("1" * width)["kind"] == "unknown"


def test_the_api_serves_every_frame_of_a_trace(tmp_path: Path) -> None:
    trace = tmp_path / "fleet.jsonl"
    assert main(["sim", "fleet", "--steps", "20", "--trace", str(trace)]) == 0
    lines = trace_lines(trace)
    with serving(str(trace), "--scenario", "fleet", log=tmp_path / "view.log") as url:
        header = _get(url + "api/header")
        assert header["robots"] == 4 and header["source"] == "trace" and header["arena"]["grid"] == [4, 4]
        frames = _get(url + "api/frames")
        assert [f["messages"] for f in frames] == [x["messages"] for x in lines]
        assert [f["fired"] for f in frames] == [x["fired"] for x in lines]
        with urllib.request.urlopen(url + "api/events?from=19", timeout=30) as r:
            events = r.read().decode()  # the source is done: the stream ends
        assert events.count("event: frame") == 2 and events.endswith("event: done\ndata: {}\n\n")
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
            frames: list[dict[str, Any]] = []
            while time.monotonic() < deadline and len(frames) < 2:
                for step, msgs in lists.items():  # published again until the viewer's subscription is up
                    body = encode_list(keys.system, step, width, [int(m, 2) for m in msgs])
                    publisher.put(keys.list, supervisor_frame({1: b"k" * 32}, keys.list, body))
                time.sleep(0.2)
                frames = _get(url + "api/frames")
            assert [(f["step"], f["messages"]) for f in frames] == sorted(lists.items())
            assert frames[0]["decoded"][1]["meaning"] == "FAST"
            assert _get(url + "api/header")["robots"] == 1
    finally:
        publisher.close()

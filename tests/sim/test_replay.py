"""``mrcps replay`` and ``mrcps export``: a run drawn and exported from its trace alone."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest

pytest.importorskip("PIL")
from conftest import run_cli
from mcap.reader import make_reader
from PIL import Image, ImageChops

from mrcps.cli import main
from mrcps.sim.mcap_export import STEP_NS, TOPICS, schema_text

STEPS = 24


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:  # type: ignore[no-untyped-def]
    """A fleet run with its trace, GIF, trajectory plot and MCAP file."""
    d = tmp_path_factory.mktemp("run")
    args = ["--trace", "t.jsonl", "--render", "run.gif", "--plot", "run.png", "--mcap", "run.mcap"]
    code = main(["sim", "fleet", "--steps", str(STEPS), "--seed", "2", *[str(d / a) if "." in a else a for a in args]])
    assert code == 0
    return d


def _frames(path: Path) -> list[Image.Image]:
    with Image.open(path) as gif:
        frames = []
        for k in range(gif.n_frames):
            gif.seek(k)
            frames.append(gif.convert("RGB"))
    return frames


def test_the_replays_gif_is_the_runs_byte_for_byte(run: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    capsys.readouterr()
    trace, gif, svg = run / "t.jsonl", run / "replay.gif", run / "r.svg"
    assert main(["replay", str(trace), "--render", str(gif), "--plot", str(svg)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["from"], out["to"]) == (0, STEPS)
    assert gif.read_bytes() == (run / "run.gif").read_bytes()
    assert svg.read_text().lstrip().startswith("<?xml")


def test_a_replayed_window_draws_the_runs_frames_of_those_steps(run: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    gif = run / "window.gif"
    assert main(["replay", str(run / "t.jsonl"), "--render", str(gif), "--from", "10", "--to", "14"]) == 0
    capsys.readouterr()
    window, full = _frames(gif), _frames(run / "run.gif")
    assert len(window) == 5
    for k, frame in enumerate(window):
        assert ImageChops.difference(frame, full[10 + k]).getbbox() is None


def test_the_mcap_file_has_every_topic_with_foxgloves_schemas_and_one_message_per_step(run: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    export = run / "export.mcap"
    assert main(["export", str(run / "t.jsonl"), "--mcap", str(export)]) == 0
    capsys.readouterr()
    assert export.read_bytes() == (run / "run.mcap").read_bytes()  # the run's and the trace's export agree
    head = json.loads((run / "t.jsonl").read_text().splitlines()[0])
    with export.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        channels = {c.topic: c for c in summary.channels.values()}
        assert sorted(channels) == sorted(TOPICS)
        for topic, channel in channels.items():
            schema = summary.schemas[channel.schema_id]
            assert (channel.message_encoding, schema.encoding, schema.name) == ("json", "jsonschema", TOPICS[topic])
            assert schema.data.decode() == schema_text(TOPICS[topic])
        assert json.loads(reader.get_summary().schemas[channels["/scene"].schema_id].data)["title"] == (
            "foxglove.SceneUpdate"
        )
        counts = summary.statistics.channel_message_counts if summary.statistics else {}
        assert all(counts[c.id] == STEPS + 1 for c in channels.values())
        scene_schema = json.loads(schema_text("foxglove.SceneUpdate"))
        steps: dict[str, list[int]] = {}
        for _schema, channel, message in reader.iter_messages():
            body = json.loads(message.data)
            steps.setdefault(channel.topic, []).append(message.log_time // STEP_NS)
            if channel.topic == "/scene" and message.log_time // STEP_NS in (0, STEPS):
                jsonschema.validate(body, scene_schema)
                ids = [e["id"] for e in body["entities"]]
                assert ids.count("arena") == 1
                assert sum(i.startswith("robot/") for i in ids) == head["robots"]
                assert sum(i.startswith("occupant/") for i in ids) == head["occupants"]
                robot = next(e for e in body["entities"] if e["id"] == "robot/1")
                assert robot["triangles"][0]["points"] and robot["arrows"]  # vision cone and heading
            if channel.topic == "/metrics":
                assert all(isinstance(v, int | float) for v in body.values())
    assert all(v == list(range(STEPS + 1)) for v in steps.values())


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["replay", "{t}", "--render", "{d}/out.mp4"], "--render: cannot write"),
        (["replay", "{t}", "--plot", "/nonexistent/x.png"], "does not exist"),
        (["replay", "{t}"], "nothing to draw"),
        (["replay", "{t}", "--plot", "{d}/x.png", "--from", "9", "--to", "3"], "before --from"),
        (["replay", "{d}/run.png", "--plot", "{d}/x.png"], "not an mrcps trace"),
        (["export", "{t}", "--mcap", "{d}/x.json"], "--mcap: cannot write"),
        (["sim", "clyde", "--steps", "2", "--mcap", "/nonexistent/x.mcap"], "does not exist"),
    ],
)
def test_outputs_that_cannot_be_written_are_refused_before_any_work(run: Path, capsys, args, fragment) -> None:  # type: ignore[no-untyped-def]
    argv = [a.format(t=run / "t.jsonl", d=run) for a in args]
    code, _, err = run_cli(capsys, *argv)
    assert code == 2
    assert err.count("\n") == 1 and fragment in err, err
    assert not Path("/nonexistent").exists()

"""Feeds and the outside-world interface."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import CLYDE
from hypothesis import given
from hypothesis import strategies as st

from mrcps import (
    Feed,
    FeedError,
    MessageError,
    OutsideWorld,
    ProductionSystem,
    Silence,
    StepRecord,
    WidthError,
    parse_rules,
)
from mrcps.bits import check_message
from mrcps.message_list import bits_to_rows, ints_to_rows, rows_to_ints


def _write(tmp_path, lines):  # type: ignore[no-untyped-def]
    path = tmp_path / "feed.jsonl"
    path.write_text("".join((json.dumps(x) if not isinstance(x, str) else x) + "\n" for x in lines))
    return path


def test_feed_posts_per_step_and_repeats(tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = _write(tmp_path, [{"step": 0, "messages": ["01"]}, {"step": 2, "messages": ["10", "11"]}])
    feed = Feed.load(path, 2)
    assert [rows_to_ints(feed.post(t)) for t in range(4)] == [[0b01], [], [0b10, 0b11], []]
    assert feed.has_more(1) and not feed.has_more(2)
    rep = Feed.load(path, 2, repeat=True)
    assert rows_to_ints(rep.post(3)) == [0b01] and rows_to_ints(rep.post(5)) == [0b10, 0b11] and rep.has_more(10**6)


def test_feed_encodes_each_distinct_posting_once(tmp_path) -> None:  # type: ignore[no-untyped-def]
    same = ["0110", "1001"]
    path = _write(tmp_path, [{"step": t, "messages": same if t % 2 else ["1111"]} for t in range(6)])
    feed = Feed.load(path, 4, repeat=True)
    posts = [feed.post(t) for t in range(12)]
    assert all(isinstance(p, np.ndarray) and p.dtype == np.uint64 and not p.flags.writeable for p in posts)
    assert posts[1] is posts[3] is posts[7] and posts[0] is posts[2]  # replayed, never re-encoded
    assert rows_to_ints(posts[1]) == [0b0110, 0b1001]
    with pytest.raises(ValueError):
        posts[1][0, 0] = 0


def test_feed_without_width_posts_strings() -> None:
    feed = Feed({0: ["01"]})
    assert list(feed.post(0)) == ["01"] and list(feed.post(1)) == []


@st.composite
def _bit_lists(draw: st.DrawFn) -> tuple[int, list[str]]:
    width = draw(st.one_of(st.integers(1, 8), st.integers(1, 300)))
    alphabet = st.sampled_from("01") if draw(st.booleans()) else st.sampled_from("01012 *\x00é")
    lengths = st.sampled_from([width, width, width, width - 1, width + 1, 0])
    messages = draw(st.lists(lengths.flatmap(lambda n: st.text(alphabet, min_size=n, max_size=n)), max_size=8))
    return width, messages


@given(_bit_lists())
def test_vectorised_encoding_agrees_with_per_string_encoding(case) -> None:  # type: ignore[no-untyped-def]
    width, messages = case
    try:
        expected = ints_to_rows([check_message(m, width) for m in messages], width)
    except (MessageError, WidthError) as exc:
        with pytest.raises(type(exc)) as info:
            bits_to_rows(messages, width)
        assert str(info.value) == str(exc)
        return
    rows = bits_to_rows(messages, width)
    assert rows.dtype == np.uint64 and rows.shape == expected.shape and (rows == expected).all()


@pytest.mark.parametrize(
    ("line", "fragment"),
    [
        ("not json", "not JSON"),
        ('{"step": 0}', "expected an object"),
        ('{"step": -1, "messages": []}', "integer >= 0"),
        ('{"step": true, "messages": []}', "integer >= 0"),
        ('{"step": 0, "messages": "01"}', "list of bit strings"),
        ('{"step": 0, "messages": ["012"]}', "step 0, message 1: not a bit string"),
        ('{"step": 0, "messages": ["011"]}', "step 0, message 1: message '011' has 3 bits, expected 2"),
        ('{"step": 7, "messages": ["01", "10", ""]}', "step 7, message 3: not a bit string"),
        ('{"step": 7, "messages": ["01", "1"]}', "step 7, message 2: message '1' has 1 bits"),
        ('{"step": 7, "messages": ["01", "1\\u0000"]}', "step 7, message 2: not a bit string"),
        ('{"step": 1, "messages": ["01", 1]}', "step 1: messages must be a list of bit strings"),
    ],
)
def test_bad_feed_lines_name_file_and_line(tmp_path, line: str, fragment: str) -> None:  # type: ignore[no-untyped-def]
    path = _write(tmp_path, [{"step": 0, "messages": []}, line])
    with pytest.raises(FeedError) as info:
        Feed.load(path, 2)
    assert info.value.line == 2 and fragment in str(info.value) and str(path) in str(info.value)


def test_bad_feed_from_the_command_line_is_one_line(tmp_path) -> None:  # type: ignore[no-untyped-def]
    good = {"step": 0, "messages": ["00011"] * 3}
    path = _write(tmp_path, [good, {"step": 1, "messages": ["00011", "0001x"]}])
    proc = subprocess.run(
        [sys.executable, "-m", "mrcps.cli", "run", str(CLYDE), "--feed", str(path), "--repeat-feed", "--quiet"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr == f"mrcps: error: {path}:2: step 1, message 2: not a bit string over {{0,1}}: '0001x'\n"


def test_duplicate_step_and_missing_file(tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = _write(tmp_path, [{"step": 1, "messages": []}, {"step": 1, "messages": []}])
    with pytest.raises(FeedError, match="given twice"):
        Feed.load(path, 2)
    with pytest.raises(FeedError, match="cannot read"):
        Feed.load(tmp_path / "nope.jsonl", 2)


class Recorder:
    """A world that posts a counter and records what it reads."""

    def __init__(self) -> None:
        self.seen: list[tuple[int, list[str]]] = []

    def post(self, step: int) -> list[str]:
        return [format(step % 4, "02b")] if step < 3 else []

    def read(self, record: StepRecord) -> None:
        self.seen.append((record.step, record.messages))

    def has_more(self, step: int) -> bool:
        return step < 2


def test_custom_world_posts_and_reads() -> None:
    world = Recorder()
    assert isinstance(world, OutsideWorld) and isinstance(Silence(), OutsideWorld)
    run = ProductionSystem(parse_rules("01 / 11\n")).run(["01"], world)
    assert run.finish().end == "halt"
    assert world.seen == [(0, ["00", "01"]), (1, ["01", "11"]), (2, ["10", "11"]), (3, [])]

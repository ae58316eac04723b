"""Feeds and the outside-world interface."""

from __future__ import annotations

import json

import pytest

from mrcps import Feed, FeedError, OutsideWorld, ProductionSystem, Silence, StepRecord, parse_rules


def _write(tmp_path, lines):  # type: ignore[no-untyped-def]
    path = tmp_path / "feed.jsonl"
    path.write_text("".join((json.dumps(x) if not isinstance(x, str) else x) + "\n" for x in lines))
    return path


def test_feed_posts_per_step_and_repeats(tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = _write(tmp_path, [{"step": 0, "messages": ["01"]}, {"step": 2, "messages": ["10", "11"]}])
    feed = Feed.load(path, 2)
    assert [list(feed.post(t)) for t in range(4)] == [["01"], [], ["10", "11"], []]
    assert feed.has_more(1) and not feed.has_more(2)
    rep = Feed.load(path, 2, repeat=True)
    assert list(rep.post(3)) == ["01"] and list(rep.post(5)) == ["10", "11"] and rep.has_more(10**6)


@pytest.mark.parametrize(
    ("line", "fragment"),
    [
        ("not json", "not JSON"),
        ('{"step": 0}', "expected an object"),
        ('{"step": -1, "messages": []}', "integer >= 0"),
        ('{"step": true, "messages": []}', "integer >= 0"),
        ('{"step": 0, "messages": "01"}', "list of bit strings"),
        ('{"step": 0, "messages": ["012"]}', "not a bit string"),
        ('{"step": 0, "messages": ["011"]}', "has 3 bits, expected 2"),
    ],
)
def test_bad_feed_lines_name_file_and_line(tmp_path, line: str, fragment: str) -> None:  # type: ignore[no-untyped-def]
    path = _write(tmp_path, [{"step": 0, "messages": []}, line])
    with pytest.raises(FeedError) as info:
        Feed.load(path, 2)
    assert info.value.line == 2 and fragment in str(info.value) and str(path) in str(info.value)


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

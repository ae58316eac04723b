"""Feed.load is total: every input gives a feed or a FeedError with a line."""

from __future__ import annotations

import pytest

from mrcps.errors import FeedError, LimitError
from mrcps.world import Feed


@pytest.mark.parametrize(
    ("data", "line", "fragment"),
    [
        (b'{"step": ' + b"9" * 5000 + b', "messages": []}\n', 1, "not JSON this reader accepts"),
        (b'{"step": 0, "messages": []}\n' + b"[" * 100_000 + b"\n", 2, "nested too deeply"),
        (b'{"step": 10000000000000000000000, "messages": []}\n', 1, "past the limit of 1,000,000,000,000"),
        (b'{"step": 0, "messages": ["' + b"0" * 100_000 + b'"]}\n', 1, "has 100000 bits, expected 2"),
        (b'{"step": 0, "messages": []}\n{"step": 1, "mess\xffages": []}\n', 2, "not UTF-8"),
        (b'{"step": 0, "messages": []}\n{"step": 1,\x00 "messages": []}\n', 2, "NUL byte"),
        (b'{"step": NaN, "messages": []}\n', 1, "integer >= 0, got nan"),
        (b'{"step": 1e400, "messages": []}\n', 1, "integer >= 0, got inf"),
    ],
)
def test_bad_feeds_give_a_feed_error_with_line(tmp_path, data: bytes, line: int, fragment: str) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "feed.jsonl"
    path.write_bytes(data)
    with pytest.raises(FeedError) as info:
        Feed.load(path, 2)
    assert info.value.line == line and fragment in str(info.value), str(info.value)[:300]
    assert len(str(info.value)) < 300


def test_bom_and_crlf_feeds_are_read(tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "feed.jsonl"
    path.write_bytes('\ufeff{"step": 0, "messages": ["01"]}\r\n{"step": 3, "messages": ["10"]}\r\n'.encode())
    feed = Feed.load(path, 2)
    assert feed.post(3).tolist() == [[2]] and feed.period == 4


def test_device_and_width_past_the_limit_are_refused(tmp_path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(FeedError, match="not a regular file"):
        Feed.load("/dev/zero", 2)
    with pytest.raises(LimitError, match="width 100,000 is past the limit of 1,024"):
        Feed.load(tmp_path / "x.jsonl", 100_000)

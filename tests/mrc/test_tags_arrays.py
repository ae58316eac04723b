"""TagLayout's array API agrees with its one-message methods (encode, decode, addressed)."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from mrcps.mrc.tags import KIND_CODES, SECONDARY, TagLayout


@st.composite
def layout_and_messages(draw: st.DrawFn) -> tuple[TagLayout, list[tuple[int | None, str, str]]]:
    robots = draw(st.integers(1, 40))
    payload = draw(st.integers(1, 80))  # past 64 bits: object arrays
    layout = TagLayout(robots, payload)
    kind = st.sampled_from(["global", *SECONDARY])
    parts = []
    for _ in range(draw(st.integers(0, 12))):
        k = draw(kind)
        robot = None if k == "global" else draw(st.integers(1, robots))
        bits = "".join(draw(st.lists(st.sampled_from("01"), min_size=payload, max_size=payload)))
        parts.append((robot, k, bits))
    return layout, parts


def _arrays(layout: TagLayout, parts: list[tuple[int | None, str, str]]) -> tuple[np.ndarray, ...]:
    robots = np.array([r or 0 for r, _, _ in parts], dtype=np.int64)
    kinds = np.array([0 if k == "global" else KIND_CODES[k] for _, k, _ in parts], dtype=np.int64)
    payloads = np.array([int(b, 2) for _, _, b in parts], dtype=layout.dtype)
    return robots, kinds, payloads


@given(layout_and_messages())
def test_encode_many_and_the_parts_agree_with_encode_and_decode(case) -> None:  # type: ignore[no-untyped-def]
    layout, parts = case
    robots, kinds, payloads = _arrays(layout, parts)
    got = layout.encode_many(robots, kinds, payloads)
    want = [int(layout.encode(r, k, b), 2) for r, k, b in parts]
    assert [int(v) for v in got] == want
    assert layout.robots_of(got).tolist() == [layout.decode(layout.encode(r, k, b)).robot or 0 for r, k, b in parts]
    assert layout.kinds_of(got).tolist() == kinds.tolist()
    assert [int(v) for v in layout.payloads_of(got)] == [int(b, 2) for _, _, b in parts]
    if layout.width <= 64 and parts:  # the same through uint64 and through engine rows
        u = np.array(want, dtype=np.uint64)
        assert layout.robots_of(u).tolist() == robots.tolist()
        assert [int(v) for v in layout.payloads_of(u)] == [int(b, 2) for _, _, b in parts]
    if parts:
        from mrcps.message_list import ints_to_rows

        rows = ints_to_rows(want, layout.width)
        assert layout.tags_of(rows).tolist() == ((robots << 2) | kinds).tolist()


@given(st.integers(1, 30), st.integers(0, 20), st.data())
def test_encode_addressed_many_agrees_with_addressed(robots: int, extra: int, data: st.DataObject) -> None:
    layout = TagLayout(robots, TagLayout(robots, 1).primary_bits + extra)
    n = data.draw(st.integers(0, 10))
    senders = data.draw(st.lists(st.integers(0, robots), min_size=n, max_size=n))
    to = data.draw(st.lists(st.integers(0, robots), min_size=n, max_size=n))
    contents = data.draw(st.lists(st.integers(0, (1 << extra) - 1), min_size=n, max_size=n))
    got = layout.encode_addressed_many(np.array(senders), np.array(to), np.array(contents, dtype=np.int64))
    want = [
        int(layout.addressed(s, a, format(c, f"0{extra}b") if extra else ""), 2)
        for s, a, c in zip(senders, to, contents, strict=True)
    ]
    assert [int(v) for v in got] == want
    assert layout.addressees_of(got).tolist() == to
    assert layout.robots_of(got).tolist() == senders

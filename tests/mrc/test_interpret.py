"""Control payloads are read from the tag bits by TagLayout the same for short lists (a lookup a
message), long lists (arrays), engine rows and messages wider than 64 bits: as decoding each."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mrcps.bits import to_bits
from mrcps.errors import MessageError
from mrcps.message_list import ints_to_rows
from mrcps.mrc.commands import Codebook
from mrcps.mrc.interpret import Interpreter, default_codebook
from mrcps.mrc.tags import TagLayout


def reference(layout: TagLayout, messages: list[int]) -> list[tuple[int, tuple[int, ...]]]:
    out: dict[int, list[int]] = {}
    for m in messages:
        try:
            d = layout.decode(to_bits(m, layout.width))
        except MessageError:  # a tag that names no segment: no robot's control message
            continue
        if d.kind == "control" and d.robot is not None and 1 <= d.robot <= layout.robots:
            out.setdefault(d.robot, []).append(int(d.payload, 2))
    return [(k, tuple(sorted(c))) for k, c in sorted(out.items())]  # robots 1…r, as commands_in keys them


@settings(max_examples=80, deadline=None)
@given(
    robots=st.integers(1, 6),
    payload=st.sampled_from([3, 5, 62, 70]),
    data=st.data(),
)
def test_controls_agree_with_decoding_each_message(robots: int, payload: int, data: st.DataObject) -> None:
    layout = TagLayout(robots, payload)
    n = data.draw(st.sampled_from([0, 5, 64, 65, 130]))
    messages = sorted(set(data.draw(st.lists(st.integers(0, 2**layout.width - 1), min_size=n, max_size=n))))
    interpreter = Interpreter(layout, [Codebook({}, payload)] * robots, "precedence")
    want = reference(layout, messages)
    assert interpreter.controls(messages) == want  # ints: short ones by lookup, long ones as arrays
    assert interpreter.controls(tuple(messages)) == want
    rows = ints_to_rows(messages, layout.width) if messages else np.zeros((0, -(-layout.width // 64)), np.uint64)
    assert interpreter.controls(rows) == want  # the engine's rows


def test_controls_and_commands_in_number_the_robots_alike() -> None:
    layout = TagLayout(3, 3)
    interpreter = Interpreter(layout, [default_codebook(3)] * 3, "precedence")
    messages = [int(layout.encode(k, "control", "000"), 2) for k in (2, 3)]  # HALT for robots 2 and 3
    assert [k for k, _ in interpreter.controls(messages)] == [2, 3] == sorted(interpreter.commands_in(messages))

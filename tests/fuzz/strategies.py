"""Hypothesis strategies for malformed inputs, and the fuzz property's time bound (issue 13).

Inputs are mutations of valid ones (the shipped examples, small generated sets) and adversarial
shapes: huge widths and numbers, NUL bytes, invalid UTF-8, byte-order marks, CRLF line ends,
duplicate headers, long tokens, deep nesting. The property every fuzz test checks: a project
error that names where, or success; never another exception, and never past :data:`BOUND` seconds.
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"

#: seconds one fuzz case may take
BOUND = 5.0


class Hang(Exception):
    """A fuzz case ran past :data:`BOUND`."""


@contextmanager
def bounded(seconds: float = BOUND) -> Iterator[None]:
    """Raise :class:`Hang` in the main thread when the block runs past ``seconds``."""

    def alarm(signum: int, frame: object) -> None:
        raise Hang(f"a fuzz case ran past {seconds} s")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _seeds(pattern: str) -> list[bytes]:
    return [p.read_bytes() for p in sorted(EXAMPLES.glob(pattern))]


RULE_SEEDS = [
    *_seeds("*.prs"),
    b"width 5\ncapacity 3\npolicy strength\nexternal 00***\na: 00011 / 10000 priority=2 strength=0.5\n",
    b"x: 0_1, ~1* / 11 source=expert protected\n",
    b"00011 / 10000\n10000 / 10001\n",
]
TOML_SEEDS = [*_seeds("*.toml")]
SCENARIO_SEEDS = [*_seeds("scenarios/*.toml")]
FEED_SEEDS = [
    *_seeds("*.jsonl"),
    b'{"step": 0, "messages": ["00011"]}\n{"step": 3, "messages": ["00010", "00011"]}\n',
]

#: adversarial fragments spliced into rule files
RULE_FRAGMENTS = [
    b"width \xc2\xb2\n",
    b"width " + b"9" * 5000 + b"\n",
    b"width 100000000000000000000\n",
    b"width 1000000000\n",
    b"capacity 99999999999999\n",
    b"width 5\nwidth 5\n",
    b"policy random\npolicy random\n",
    b"external 00***\nexternal 00***\n",
    b"00011 / 10000 strength\n",
    b"00011 / 10000 priority=" + b"9" * 5000 + b"\n",
    b"00011 / 10000 strength=nan\n",
    b"00011 / 10000 strength=1e400\n",
    b"\x00",
    b"\xff\xfe",
    b"\xef\xbb\xbf",
    b"\r\n",
    b"\r",
    b"\x0c",
    b"0" * 5000 + b" / " + b"1" * 5000 + b"\n",
    b"a: " + b"0" * 100_000 + b"\n",
    b"@99999999999.posted:011 / 10000\n",
    b"@global:" + b"1" * 3000 + b" / 10000\n",
    b"~~00011 / 10000\n",
    b"a: 00011 / 10000\na: 00011 / 10000\n",
    b"x" * 100_000,
    b"#" * 1000 + b"\n",
    b"@0>self:01_**** / @self>0:11_0000\n",
    b"00*11 / 1*000\n",
    b"\xe2\x80\xa8",
]

TOML_FRAGMENTS = [
    b"count = 100000\n",
    b'count = "x"\n',
    b"count = {}\n",
    b"count = " + b"9" * 5000 + b"\n",
    b"payload = 100000000\n",
    b"capacity = -1\n",
    b"seed = -1\n",
    b"epsilon = nan\n",
    b"epsilon = inf\n",
    b"subroutines = 99999999\n",
    b'program = "/dev/zero"\n',
    b'program = "' + b"p" * 100_000 + b'"\n',
    b'program = ["clyde.prs", "clyde.prs"]\n',
    b"x = " + b"[" * 3000 + b"]" * 3000 + b"\n",
    b"[system]\n[system]\n",
    b"[[robot]]\n",
    b'name = "a"\nname = "b"\n',
    b"\x00",
    b"\xff",
    b"\xef\xbb\xbf",
    b"\r\n",
    b'codebook = {"0000000000000000000000" = "HALT"}\n',
    b'codebook = {"1" = "HALT", "10" = "FAST"}\n',
    b'policy = "nope"\n',
    b'controller = "random"\n',
]

FEED_FRAGMENTS = [
    b'{"step": ' + b"9" * 5000 + b', "messages": []}\n',
    b"[" * 100_000 + b"\n",
    b'{"step": 10000000000000000000000, "messages": []}\n',
    b'{"step": -1, "messages": []}\n',
    b'{"step": NaN, "messages": []}\n',
    b'{"step": 1e400, "messages": []}\n',
    b'{"step": 0, "messages": ["' + b"0" * 100_000 + b'"]}\n',
    b'{"step": 0, "messages": [1, 2]}\n',
    b'{"step": 0, "messages": []}\n{"step": 0, "messages": []}\n',
    b'{"step": 0}\n',
    b"[]\n",
    b"\x00",
    b"\xff",
    b"\xef\xbb\xbf",
    b"\r\n",
    b'{"step": 0, "messages": ["0001\\u0000"]}\n',
]


@st.composite
def mutated(draw: st.DrawFn, seeds: list[bytes], fragments: list[bytes]) -> bytes:
    """A seed with a few edits: bytes replaced, deleted or inserted, fragments spliced in, lines
    duplicated or dropped, CRLF line ends or a BOM."""
    data = bytearray(draw(st.sampled_from(seeds)))
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["byte", "delete", "insert", "fragment", "fragment", "line", "crlf", "bom"]))
        pos = draw(st.integers(0, len(data)))
        if op == "byte" and data:
            data[min(pos, len(data) - 1)] = draw(st.integers(0, 255))
        elif op == "delete":
            del data[pos : pos + draw(st.integers(1, 16))]
        elif op == "insert":
            data[pos:pos] = draw(st.binary(min_size=1, max_size=8))
        elif op == "fragment":
            line_start = data.rfind(b"\n", 0, pos) + 1
            data[line_start:line_start] = draw(st.sampled_from(fragments))
        elif op == "line":
            lines = bytes(data).split(b"\n")
            i = draw(st.integers(0, len(lines) - 1))
            if draw(st.booleans()):
                lines.insert(i, lines[i])
            else:
                del lines[i]
            data = bytearray(b"\n".join(lines))
        elif op == "crlf":
            data = bytearray(bytes(data).replace(b"\n", b"\r\n"))
        else:
            data[0:0] = b"\xef\xbb\xbf"
    return bytes(data)


def rule_files() -> st.SearchStrategy[bytes]:
    """Malformed (and some valid) rule files and robot-relative programs."""
    return st.one_of(
        mutated(RULE_SEEDS, RULE_FRAGMENTS),
        st.lists(st.sampled_from(RULE_FRAGMENTS), min_size=1, max_size=4).map(b"".join),
        st.binary(max_size=200),
    )


def toml_files() -> st.SearchStrategy[bytes]:
    """Malformed (and some valid) system files."""
    return st.one_of(
        mutated(TOML_SEEDS, TOML_FRAGMENTS),
        st.lists(st.sampled_from(TOML_FRAGMENTS), min_size=1, max_size=3).map(
            lambda parts: b'[[robot]]\nprogram = "clyde.prs"\n' + b"".join(parts)
        ),
    )


#: adversarial fragments spliced into scenario files (the world's and the run's values)
SCENARIO_FRAGMENTS = [
    b"width = nan\n",
    b"height = inf\n",
    b"width = -1.0\n",
    b"width = 1e400\n",
    b"grid = [100000, 100000]\n",
    b"grid = [0, 4]\n",
    b'grid = "x"\n',
    b"rats = 100000000\n",
    b"rats = -3\n",
    b"humans = " + b"9" * 5000 + b"\n",
    b"robot_speed = nan\n",
    b"robot_fast_speed = inf\n",
    b"elephant_speed = nan\n",
    b"steps = -1\n",
    b"steps = 100000000000000000000\n",
    b"seed = -1\n",
    b'lock_mode = "quadrant"\n',
    b"locks = 3\n",
    b"rats_caught = nan\n",
    b"[payoff]\nrats_caught = inf\n",
    b"[world]\n[world]\n",
    b"[scenario]\n",
    b"x = " + b"[" * 3000 + b"]" * 3000 + b"\n",
    *TOML_FRAGMENTS,
]


def scenario_files() -> st.SearchStrategy[bytes]:
    """Malformed (and some valid) scenario files."""
    return mutated(SCENARIO_SEEDS, SCENARIO_FRAGMENTS)


def feed_files() -> st.SearchStrategy[bytes]:
    """Malformed (and some valid) feed files."""
    return st.one_of(
        mutated(FEED_SEEDS, FEED_FRAGMENTS),
        st.lists(st.sampled_from(FEED_FRAGMENTS), min_size=1, max_size=3).map(b"".join),
        st.binary(max_size=200),
    )

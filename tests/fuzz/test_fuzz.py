"""Fuzzing in the suite (issue 13): rule files, system TOML, feeds and network frames.

Each test runs a fixed budget of generated inputs (``derandomize``: the same ones every run, so
a failure reproduces) through the code that reads them, and checks the property: success, or a
project error (:class:`~mrcps.errors.MrcpsError`) whose one-line message names the file (and,
for rule files and feeds, the line); never another exception, never a case past 5 s. Budgets:
2,000 rule files, 1,000 system files, 500 scenario files (loaded, built and run two steps),
500 feeds, 1,000 frames.
"""

from __future__ import annotations

import io
import shutil
import struct
import zlib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mrcps.cli import COMMANDS, build_parser
from mrcps.errors import FeedError, FrameError, MrcpsError, RuleSyntaxError
from mrcps.mrc.tags import TagLayout
from mrcps.runtime.frames import HEADER, decode_list, decode_post, encode_list, encode_post, parse_post
from mrcps.runtime.protocol import decode
from mrcps.selection import Candidate
from mrcps.world import Feed

from .strategies import EXAMPLES, bounded, feed_files, rule_files, scenario_files, toml_files

RULE_FILES, TOML_FILES, SCENARIO_FILES, FEEDS, FRAMES = 2000, 1000, 500, 500, 1000

FUZZ = settings(
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
)
PARSER = build_parser()


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A directory holding the shipped programs, so that mutated system files find theirs."""
    d = tmp_path_factory.mktemp("fuzz")
    for p in EXAMPLES.glob("*.prs"):
        shutil.copy(p, d / p.name)
    return d


def _command(*argv: str) -> int:
    args = PARSER.parse_args(list(argv))
    return COMMANDS[args.command](args, io.StringIO())


def _located(exc: MrcpsError, path: Path) -> None:
    text = str(exc)
    assert str(path) in text, text[:300]
    assert "\n" not in text and len(text) < 600 + len(str(path)), text[:300]
    if isinstance(exc, RuleSyntaxError | FeedError):
        assert exc.path == str(path) and exc.line >= 0


@settings(FUZZ, max_examples=RULE_FILES // 2)
@given(data=rule_files())
def test_fuzz_rule_files_through_check(workdir: Path, data: bytes) -> None:
    _checks_cleanly(workdir / "case.prs", data)


def _checks_cleanly(path: Path, data: bytes) -> None:
    """``mrcps check`` on a file of ``data`` answers ok or not (exit 0 or 1), or fails with one
    error that names the file."""
    path.write_bytes(data)
    with bounded():
        try:
            code = _command("check", str(path), "--cover-timeout", "1")
        except MrcpsError as exc:
            _located(exc, path)
        else:
            assert code in (0, 1)


@settings(FUZZ, max_examples=RULE_FILES // 2)
@given(data=rule_files())
def test_fuzz_rule_files_through_fmt(workdir: Path, data: bytes) -> None:
    path = workdir / "case-fmt.prs"
    path.write_bytes(data)
    with bounded():
        try:
            _command("fmt", "--write", str(path))
        except MrcpsError as exc:
            _located(exc, path)
            return
        # what fmt wrote is canonical: fmt --check accepts it, and it reads again
        assert _command("fmt", "--check", str(path)) == 0


@settings(FUZZ, max_examples=TOML_FILES)
@given(data=toml_files())
def test_fuzz_system_files_through_check(workdir: Path, data: bytes) -> None:
    _checks_cleanly(workdir / "case.toml", data)


@settings(FUZZ, max_examples=SCENARIO_FILES)
@given(data=scenario_files())
def test_fuzz_scenario_files(workdir: Path, data: bytes) -> None:
    from mrcps.sim.scenario import load_scenario
    from mrcps.sim.simulation import Simulation

    (workdir / "scenarios").mkdir(exist_ok=True)
    path = workdir / "scenarios" / "case.toml"  # its programs ("../clyde.prs") are in workdir
    path.write_bytes(data)
    with bounded():
        try:
            sim = Simulation(load_scenario(path))
            for _ in sim.run(2):
                pass
        except MrcpsError as exc:
            _located(exc, path)


@settings(FUZZ, max_examples=FEEDS)
@given(data=feed_files(), width=st.sampled_from([2, 5, 70]))
def test_fuzz_feeds(workdir: Path, data: bytes, width: int) -> None:
    path = workdir / "case.jsonl"
    path.write_bytes(data)
    with bounded():
        try:
            feed = Feed.load(path, width, repeat=True)
        except FeedError as exc:
            _located(exc, path)
        else:
            assert feed.post(0) is not None


SYSTEM, WIDTH = "fuzz", 12
LAYOUT = TagLayout(3, 8)
NONCE = "0123456789abcdef"


def _valid_frame(kind: str, count: int, robot: int) -> bytes:
    if kind == "list":
        return encode_list(SYSTEM, 7, LAYOUT.width, [(i * 37) % (1 << LAYOUT.width) for i in range(count)])
    seg = LAYOUT.segment(robot, "control")
    cands = [Candidate(seg.value | i, i, 1.0, ((robot - 1) << 32) | i) for i in range(count)]
    return encode_post(SYSTEM, 7, robot, NONCE, LAYOUT.width, cands, [f"p{i}" for i in range(count)])


@st.composite
def frames(draw: st.DrawFn) -> bytes:
    """Valid frames with mutations: raw bytes (mostly caught by the checksum), or header fields and
    body bytes changed with the checksum made right again, so that the decoders' own checks run."""
    frame = bytearray(_valid_frame(draw(st.sampled_from(["list", "post"])), draw(st.integers(0, 4)), 1))
    how = draw(st.sampled_from(["raw", "header", "body", "body", "truncate", "json"]))
    if how == "json":
        return draw(
            st.one_of(
                st.binary(max_size=64),
                st.sampled_from([b"[" * 100_000, b'{"a": ' + b"9" * 5000 + b"}", b"{}", b"null", b"\xff"]),
            )
        )
    if how == "raw":
        for _ in range(draw(st.integers(1, 4))):
            frame[draw(st.integers(0, len(frame) - 1))] = draw(st.integers(0, 255))
        return bytes(frame)
    if how == "truncate":
        return bytes(frame[: draw(st.integers(0, len(frame)))])
    fields = list(HEADER.unpack_from(frame))
    body = bytearray(frame[HEADER.size :])
    if how == "header":
        i = draw(st.sampled_from([5, 6, 8, 9, 10]))  # step, sender, width, words, count
        fields[i] = draw(st.sampled_from([0, 1, 2, 3, 255, 65535, 1 << 31, (1 << 32) - 1]))
        if i == 5:
            fields[i] = draw(st.integers(-(1 << 63), (1 << 63) - 1))
        if i in (8, 9):
            fields[i] &= 0xFFFF
    else:
        for _ in range(draw(st.integers(1, 6))):
            if body and draw(st.booleans()):
                body[draw(st.integers(0, len(body) - 1))] = draw(st.integers(0, 255))
            else:
                body[len(body) :] = draw(st.binary(max_size=12))
    fields[-1] = zlib.crc32(bytes(body))
    return HEADER.pack(*fields) + bytes(body)


@settings(FUZZ, max_examples=FRAMES)
@given(frame=frames())
def test_fuzz_frames(frame: bytes) -> None:
    with bounded():
        for decoder in (
            lambda: decode_list(frame, SYSTEM, LAYOUT.width),
            lambda: decode_post(frame, SYSTEM, LAYOUT.width),
            lambda: parse_post(frame, system=SYSTEM, key_robot=1, expected_step=7, nonce=NONCE, layout=LAYOUT),
            lambda: decode(frame),
        ):
            try:
                decoder()
            except FrameError as exc:
                assert "\n" not in str(exc) and len(str(exc)) < 500
            except struct.error:  # pragma: no cover - reported as a failure below
                raise AssertionError("struct.error escaped a frame decoder") from None

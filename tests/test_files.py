"""The one bounded reader (mrcps.files): regular files only, size-capped, never blocking."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mrcps.errors import ConfigError, LimitError
from mrcps.files import open_regular, read_bounded, read_lines, read_text


@pytest.fixture
def fifo(tmp_path: Path) -> Path:
    path = tmp_path / "fifo"
    os.mkfifo(path)
    return path


def _quickly(call: object, seconds: float = 5.0) -> BaseException | None:
    """Run ``call`` on a thread; fail (instead of hanging the suite) if it has not returned in time."""
    caught: list[BaseException] = []

    def run() -> None:
        try:
            call()  # type: ignore[operator]
        except BaseException as exc:  # handed back to the test
            caught.append(exc)

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(seconds)
    if t.is_alive():
        pytest.fail(f"{call} blocked for {seconds} s")
    return caught[0] if caught else None


def test_a_fifo_without_a_writer_is_refused_at_once(fifo: Path) -> None:
    start = time.monotonic()
    err = _quickly(lambda: read_bounded(fifo, "users file", option="--users"))
    assert isinstance(err, ConfigError)
    assert str(err) == f"{fifo}: --users: cannot read the users file: not a regular file (a FIFO)"
    assert time.monotonic() - start < 2


def test_a_fifo_with_a_writer_is_refused_unread(fifo: Path) -> None:
    # a writer that would feed it for ever: it is never read
    fd = os.open(fifo, os.O_RDWR | os.O_NONBLOCK)
    try:
        os.write(fd, b"robot1:pw\n")
        err = _quickly(lambda: read_text(fifo, "users file"))
        assert isinstance(err, ConfigError) and "not a regular file (a FIFO)" in str(err)
        assert os.read(fd, 100) == b"robot1:pw\n"  # still there: nothing read it
    finally:
        os.close(fd)


@pytest.mark.parametrize(
    ("path", "kind"), [("/dev/zero", "a character device"), ("/dev/null", "a character device"), ("/", "a directory")]
)
def test_devices_and_directories_are_refused_unread(path: str, kind: str) -> None:
    with pytest.raises(ConfigError, match=f"^{path}: --key: cannot read the key: not a regular file \\({kind}\\)$"):
        read_bounded(path, "key", option="--key")


def test_a_missing_file_names_the_path_and_the_option(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="missing: --resume: cannot read the checkpoint: No such file"):
        read_bounded(tmp_path / "missing", "checkpoint", option="--resume")


def test_a_file_past_its_limit_is_refused_as_a_limit(tmp_path: Path) -> None:
    path = tmp_path / "big"
    path.write_bytes(b"x" * 101)
    with pytest.raises(LimitError, match=r"big: --users: file size 101 is past the limit of 100$") as err:
        read_bounded(path, "users file", 100, option="--users")
    assert (err.value.value, err.value.maximum) == (101, 100)
    path.write_bytes(b"x" * 100)
    assert read_bounded(path, "users file", 100) == b"x" * 100


def test_a_symlink_to_a_fifo_is_refused(tmp_path: Path, fifo: Path) -> None:
    link = tmp_path / "link.toml"
    link.symlink_to(fifo)
    err = _quickly(lambda: read_text(link, "scenario file"))
    assert isinstance(err, ConfigError) and "not a regular file (a FIFO)" in str(err)


def test_open_regular_checks_the_opened_descriptor(tmp_path: Path, fifo: Path) -> None:
    # what is read is what was checked: a path swapped for a FIFO after the open cannot be read through it
    path = tmp_path / "users"
    path.write_text("robot1:pw\n")
    with open_regular(path, "users file") as f:
        os.replace(fifo, path)
        assert f.read() == b"robot1:pw\n"


def test_not_utf8_names_the_line(tmp_path: Path) -> None:
    path = tmp_path / "users"
    path.write_bytes(b"a:b\nc:\xff\n")
    with pytest.raises(ConfigError, match=r"users:2: the users file is not UTF-8 text \(byte 0xff\)"):
        read_text(path, "users file")


def test_read_lines_refuses_a_fifo_at_the_call(fifo: Path) -> None:
    err = _quickly(lambda: read_lines(fifo, "trace", option="--replay-absences"))
    assert isinstance(err, ConfigError)
    assert str(err) == f"{fifo}: --replay-absences: cannot read the trace: not a regular file (a FIFO)"


def test_read_lines_caps_a_line_and_names_it(tmp_path: Path) -> None:
    path = tmp_path / "trace.jsonl"
    path.write_bytes(b"{}\n" + b"x" * 11 + b"\n{}\n")
    lines = read_lines(path, "trace", limit=10)
    assert next(lines) == (1, "{}")
    with pytest.raises(ConfigError, match=r"trace.jsonl:2: a line of the trace longer than the limit of 10 bytes"):
        next(lines)
    path.write_bytes(b"x" * 1000)  # no newline at all: still read only limit + 2 bytes of it
    with pytest.raises(ConfigError, match=r"trace\.jsonl:1: a line of the trace longer"):
        list(read_lines(path, "trace", limit=10))


_LINE = st.text(alphabet=st.characters(codec="utf-8", exclude_characters="\n\r"), max_size=30)  # text a file can hold


@given(st.lists(_LINE, max_size=8), st.booleans())
def test_read_lines_gives_the_lines_of_the_text(lines: list[str], crlf: bool) -> None:
    import tempfile

    ending = "\r\n" if crlf else "\n"
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "t"
        path.write_bytes(ending.join(lines).encode())
        expected = ending.join(lines).split(ending)
        if expected[-1] == "":
            expected.pop()  # the text ends with a line ending: no empty line after it
        assert [text for _, text in read_lines(path, "trace")] == expected
        assert [n for n, _ in read_lines(path, "trace", first=2)] == list(range(2, 2 + len(expected)))

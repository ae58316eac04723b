"""Internal: the one reader of the files a user names: regular files only, of bounded size, never blocking.

Every file mrcps reads on a user's behalf (rule files, feeds, system and scenario ``.toml``
files, ``--users``, ``--key``, ``--supervisor-key``, ``--password-file``, ``--resume``,
``--replay-absences``, traces, populations) is opened by :func:`open_regular`: the path is opened
with ``O_NONBLOCK`` (a FIFO without a writer does not block the open), the *opened descriptor* is
checked (``fstat``: what is read is what was checked, whatever is renamed meanwhile), and
anything but a regular file is refused unread, so a FIFO never hangs a command and ``/dev/zero``
is never read until memory runs out. :func:`read_bounded` then reads at most ``limit + 1`` bytes
and refuses a file past its limit (:mod:`mrcps.limits`); a trace, which may be large, is read a
line at a time by :func:`read_lines`, each line of at most
:data:`~mrcps.limits.MAX_TRACE_LINE_BYTES`.

Every refusal is a :class:`~mrcps.errors.ConfigError` (a size: a
:class:`~mrcps.errors.LimitError`) whose one line names the path, the option (when the command
line gives one) and what is wrong.

Examples:
    >>> import os, tempfile
    >>> d = tempfile.mkdtemp()
    >>> fifo = os.path.join(d, "fifo")
    >>> os.mkfifo(fifo)
    >>> read_bounded(fifo, "users file", option="--users")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    mrcps.errors.ConfigError: .../fifo: --users: cannot read the users file: not a regular file (a FIFO)
    >>> read_bounded("/dev/zero", "key file", option="--key")
    Traceback (most recent call last):
    ...
    mrcps.errors.ConfigError: /dev/zero: --key: cannot read the key file: not a regular file (a character device)
"""

from __future__ import annotations

import io
import os
import stat
from collections.abc import Generator
from pathlib import Path

from mrcps.errors import ConfigError, LimitError
from mrcps.limits import MAX_RULE_BYTES, MAX_TRACE_LINE_BYTES

__all__ = ["file_size", "open_regular", "read_bounded", "read_lines", "read_text"]

#: bytes read at a time (a file is never read in one allocation of its limit)
CHUNK = 1 << 20

_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def _kind(mode: int) -> str:
    return next((name for test, name in _KINDS if test(mode)), "not a file")


def open_regular(path: str | Path, what: str, *, option: str | None = None) -> io.BufferedReader:
    """Open ``path`` for reading (binary) if it is a regular file; refuse anything else unread.

    The open never blocks (``O_NONBLOCK``: a FIFO without a writer opens at once) and the check is
    of the opened descriptor (``fstat``), so nothing can be swapped in between the check and the read.

    Args:
        path: the file.
        what: what the file is, for the error (``"users file"``).
        option: the command-line option that named it, for the error.

    Raises:
        ConfigError: it cannot be opened, or is not a regular file (a FIFO, a device, a directory).
    """
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise ConfigError(f"cannot read the {what}: {exc.strerror or exc}", path=path, option=option) from None
    except ValueError:  # a path holding a NUL character
        raise ConfigError(f"cannot read the {what}: the path holds a NUL character", option=option) from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise ConfigError(f"cannot read the {what}: not a regular file ({_kind(mode)})", path=path, option=option)
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def file_size(path: str | Path, what: str, *, option: str | None = None) -> int:
    """The size in bytes of the regular file ``path``, opened as :func:`open_regular` opens it and
    not read (what checks a file named now and read later, such as a scenario's programs).

    Raises:
        ConfigError: not a readable regular file (:func:`open_regular`).
    """
    with open_regular(path, what, option=option) as f:
        return os.fstat(f.fileno()).st_size


def read_bounded(path: str | Path, what: str, limit: int = MAX_RULE_BYTES, *, option: str | None = None) -> bytes:
    """The bytes of the regular file ``path`` if it holds at most ``limit`` of them.

    At most ``limit + 1`` bytes are read (in chunks of :data:`CHUNK`), so a file that grows while
    it is read is refused too.

    Raises:
        ConfigError: not a readable regular file (:func:`open_regular`).
        LimitError: more than ``limit`` bytes.
    """
    with open_regular(path, what, option=option) as f:
        size = os.fstat(f.fileno()).st_size
        if size > limit:
            raise LimitError("file size", size, limit, path=path, option=option)
        chunks: list[bytes] = []
        got = 0
        try:
            while got <= limit and (chunk := f.read(min(CHUNK, limit + 1 - got))):
                chunks.append(chunk)
                got += len(chunk)
        except OSError as exc:
            raise ConfigError(f"cannot read the {what}: {exc.strerror or exc}", path=path, option=option) from None
    if got > limit:
        raise LimitError("file size", got, limit, path=path, option=option)
    return b"".join(chunks)


def read_text(path: str | Path, what: str, limit: int = MAX_RULE_BYTES, *, option: str | None = None) -> str:
    """The UTF-8 text of the regular file ``path`` of at most ``limit`` bytes (:func:`read_bounded`).

    Raises:
        ConfigError: not a readable regular file, or not UTF-8 (naming the line).
        LimitError: more than ``limit`` bytes.
    """
    data = read_bounded(path, what, limit, option=option)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise ConfigError(
            f"the {what} is not UTF-8 text (byte 0x{data[exc.start]:02x})", path=path, line=line, option=option
        ) from None


def read_lines(
    path: str | Path,
    what: str,
    *,
    limit: int = MAX_TRACE_LINE_BYTES,
    option: str | None = None,
    first: int = 1,
) -> Generator[tuple[int, str], None, None]:
    """``(line number, text)`` for each line of the regular file ``path``, read as asked for.

    The file is opened (and refused when it is not a regular file) at the call, not at the first
    ``next``; each line is at most ``limit`` bytes (its newline not counted) and is given without its
    line ending. The file is closed when the iterator is exhausted or closed.

    Args:
        path: the file.
        what: what the file is, for the errors.
        limit: the most bytes of one line.
        option: the command-line option that named it, for the errors.
        first: the number of the first line.

    Raises:
        ConfigError: not a readable regular file; a line that is longer than ``limit`` or not
            UTF-8 (naming the line).
    """
    f = open_regular(path, what, option=option)
    return _lines(f, path, what, limit, option, first)


def _lines(
    f: io.BufferedReader, path: str | Path, what: str, limit: int, option: str | None, first: int
) -> Generator[tuple[int, str], None, None]:
    with f:
        for n in range(first, 1 << 62):
            try:
                raw = f.readline(limit + 2)  # the line ending (up to 2 bytes) is not counted
            except OSError as exc:
                raise ConfigError(f"cannot read the {what}: {exc.strerror or exc}", path=path, option=option) from None
            if not raw:
                return
            body = raw[:-1] if raw.endswith(b"\n") else raw
            body = body[:-1] if body.endswith(b"\r") else body
            if len(body) > limit:
                raise ConfigError(
                    f"a line of the {what} longer than the limit of {limit:,} bytes", path=path, line=n, option=option
                )
            try:
                yield n, body.decode("utf-8")
            except UnicodeDecodeError as exc:
                raise ConfigError(
                    f"the {what} is not UTF-8 text (byte 0x{body[exc.start]:02x})", path=path, line=n, option=option
                ) from None

"""Reading rule text: a regular file of bounded size, NUL-free UTF-8, every refusal a
:class:`~mrcps.errors.RuleSyntaxError` naming line and column; re-exported by :mod:`mrcps.rulefile`."""

from __future__ import annotations

from pathlib import Path

from mrcps.errors import ConfigError, RuleSyntaxError
from mrcps.files import read_bounded
from mrcps.limits import MAX_RULE_BYTES

__all__ = ["read_rule_text", "read_text_bounded"]


def read_text_bounded(path: str | Path, what: str = "rule file", limit: int = MAX_RULE_BYTES) -> str:
    """The UTF-8 text of a regular file of at most ``limit`` bytes (:func:`mrcps.files.read_bounded`).

    A FIFO or a device (``/dev/zero``) is refused unread, a longer file as soon as it passes the
    limit, a file that holds a NUL byte at its first one; a leading byte-order mark is kept (the
    parsers skip it).

    Raises:
        RuleSyntaxError: it cannot be read, is not a regular file, is too long, holds a NUL byte,
            or is not UTF-8; the message names line and column.
    """
    try:
        data = read_bounded(path, what, limit)
    except ConfigError as exc:
        raise RuleSyntaxError(exc.reason, path=path) from None
    nul = data.find(b"\0")
    if nul >= 0:
        line, column = data.count(b"\n", 0, nul) + 1, nul - data.rfind(b"\n", 0, nul)
        raise RuleSyntaxError(f"a NUL byte: a {what} is text", path=path, line=line, column=column)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        head = data[: exc.start]
        line, column = head.count(b"\n") + 1, len(head) - head.rfind(b"\n")
        raise RuleSyntaxError(
            f"not UTF-8: byte 0x{data[exc.start]:02x} ({exc.reason})", path=path, line=line, column=column
        ) from None


def read_rule_text(path: str | Path) -> str:
    """The text of a rule file (see :func:`read_text_bounded`).

    Raises:
        RuleSyntaxError: when it cannot be read, is too long, or is not UTF-8 text.
    """
    return read_text_bounded(path)

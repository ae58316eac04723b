"""The message list (paper §II) and message encodings.

A message list holds at most ``m`` *distinct* ``n``-bit messages. It is erased
and rebuilt every step. :class:`MessageList` is the immutable, sorted view the
public API hands out; the engine keeps lists internally either as Python ints
(small production sets) or as ``uint64`` rows of ``ceil(n/64)`` words, most
significant word first (large sets, vectorised matching).

Examples:
    >>> ml = MessageList.of(["10000", "00011", "10000"], width=5)
    >>> list(ml)
    ['00011', '10000']
    >>> "10000" in ml
    True
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence

import numpy as np
import numpy.typing as npt

from mrcps.bits import check_message, to_bits
from mrcps.errors import MessageError, WidthError
from mrcps.limits import check_limit

__all__ = ["MessageList", "bits_to_rows", "encode_messages", "first_bad_bits", "rows_to_ints", "words_for"]

_WORD = (1 << 64) - 1

Rows = npt.NDArray[np.uint64]


def words_for(width: int) -> int:
    """Number of 64-bit words a message of ``width`` bits occupies."""
    return (width + 63) // 64


def ints_to_rows(values: Sequence[int], width: int) -> Rows:
    """Encode integer messages as an ``(N, W)`` ``uint64`` array."""
    w = words_for(width)
    if w == 1:
        return np.array(values, dtype=np.uint64).reshape(-1, 1)
    out = np.empty((len(values), w), dtype=np.uint64)
    for i, v in enumerate(values):
        out[i] = [(v >> (64 * (w - 1 - j))) & _WORD for j in range(w)]
    return out


def rows_to_ints(rows: Rows) -> list[int]:
    """Decode an ``(N, W)`` ``uint64`` array into integer messages."""
    if rows.shape[1] == 1:
        return [int(v) for v in rows[:, 0].tolist()]
    result = []
    for row in rows.tolist():
        v = 0
        for word in row:
            v = (v << 64) | int(word)
        result.append(v)
    return result


def first_bad_bits(messages: Sequence[str], width: int) -> int | None:
    """Index of the first string that is not a ``width``-bit message over {0,1}, or ``None``.

    Vectorised: the strings are checked as one array of code points, not one by one.
    """
    n = len(messages)
    if not n:
        return None
    check_limit("width", width)
    lens = np.fromiter(map(len, messages), dtype=np.int64, count=n)
    # longer strings are truncated here, shorter ones padded with NUL: both are caught by ``lens``
    codes = np.array(messages, dtype=f"<U{width}").view(np.uint32).reshape(n, width)
    bad = (lens != width) | ((codes | np.uint32(1)) != np.uint32(ord("1"))).any(axis=1)
    return int(np.argmax(bad)) if bad.any() else None


def bits_to_rows(messages: Sequence[str], width: int) -> Rows:
    """Validate bit strings and encode them as an ``(N, W)`` ``uint64`` array, all at once.

    Gives the same rows as :func:`ints_to_rows` of :func:`mrcps.bits.check_message` per
    string, and raises the same error for the first bad string.

    Raises:
        MessageError: a string that is not over {0,1}.
        WidthError: a string of another width.

    Examples:
        >>> bits_to_rows(["101", "011"], 3).tolist()
        [[5], [3]]
    """
    w = words_for(width)
    bad = first_bad_bits(messages, width)
    if bad is not None:
        check_message(messages[bad], width)  # raises with the usual message
        raise MessageError(f"not a bit string over {{0,1}}: {messages[bad]!r}")  # pragma: no cover
    n = len(messages)
    if not n:
        return np.empty((0, w), dtype=np.uint64)
    bits = np.zeros((n, 64 * w), dtype=np.uint8)
    codes = np.array(messages, dtype=f"<U{width}").view(np.uint32).reshape(n, width)
    bits[:, 64 * w - width :] = codes == np.uint32(ord("1"))
    return np.packbits(bits, axis=1).view(">u8").astype(np.uint64)


def encode_messages(messages: Iterable[str | int] | Rows, width: int) -> list[int]:
    """Validate messages (bit strings, ints or encoded rows) and return them as ints.

    Raises:
        MessageError: a string that is not over {0,1}, or a value that is not an int.
        WidthError: a message of another width, or an int too large for the width.
    """
    if isinstance(messages, np.ndarray):
        return _check_rows(messages, width)
    out = []
    limit = 1 << width
    for m in messages:
        if isinstance(m, str):
            out.append(check_message(m, width))
        elif isinstance(m, (int, np.integer)) and not isinstance(m, bool):
            v = int(m)
            if not 0 <= v < limit:
                raise WidthError(f"message value {v} does not fit in {width} bits")
            out.append(v)
        else:
            raise MessageError(f"a message must be a bit string or an int, got {type(m).__name__}")
    return out


def _check_rows(rows: Rows, width: int) -> list[int]:
    w = words_for(width)
    if rows.dtype != np.uint64 or rows.ndim != 2 or rows.shape[1] != w:
        raise WidthError(f"encoded messages must be a uint64 array of shape (N, {w}), got {rows.dtype} {rows.shape}")
    top_bits = width - 64 * (w - 1)
    if top_bits < 64 and rows.size and int(rows[:, 0].max()) >> top_bits:
        raise WidthError(f"an encoded message has bits above width {width}")
    return rows_to_ints(rows)


class MessageList:
    """An immutable message list: distinct ``width``-bit messages, sorted.

    Iterating yields bit strings in ascending order; ``values`` holds the ints.
    """

    __slots__ = ("_values", "width")

    def __init__(self, values: Iterable[int], width: int) -> None:
        self.width = width
        self._values = tuple(sorted(set(values)))

    @classmethod
    def of(cls, messages: Iterable[str | int], width: int) -> MessageList:
        """Build a list from bit strings or ints, validating each one."""
        return cls(encode_messages(messages, width), width)

    @property
    def values(self) -> tuple[int, ...]:
        """The messages as ascending ints."""
        return self._values

    def bits(self) -> list[str]:
        """The messages as ascending bit strings."""
        return [to_bits(v, self.width) for v in self._values]

    def __iter__(self) -> Iterator[str]:
        return iter(self.bits())

    def __len__(self) -> int:
        return len(self._values)

    def __contains__(self, message: object) -> bool:
        if isinstance(message, str):
            try:
                return check_message(message, self.width) in self._values
            except (MessageError, WidthError):
                return False
        return message in self._values

    def __eq__(self, other: object) -> bool:
        return isinstance(other, MessageList) and (self.width, self._values) == (other.width, other._values)

    def __hash__(self) -> int:
        return hash((self.width, self._values))

    def __repr__(self) -> str:
        return f"MessageList({self.bits()!r}, width={self.width})"

"""Internal: bit strings and ternary patterns (paper §II).

Messages are n-bit strings over {0,1}; conditions are n-character strings over
{0,1,*}. Internally a message is a Python ``int`` (bit ``n-1`` is the first
character) and a pattern is a ``(mask, value)`` pair: ``mask`` has a 1 where the
pattern cares, ``value`` holds the cared-for bits. A message ``m`` matches a
pattern when ``m & mask == value``.

Examples:
    >>> mask_value("0011*")
    (30, 6)
    >>> to_bits(from_bits("10011"), 5)
    '10011'
"""

from __future__ import annotations

import re
from collections.abc import Iterable

from mrcps.errors import MessageError, WidthError, cut

__all__ = [
    "check_message",
    "from_bits",
    "mask_value",
    "pattern_matches",
    "to_bits",
]

_BITS = re.compile(r"[01]+")
_PATTERN = re.compile(r"[01*]+")


def from_bits(bits: str) -> int:
    """Return the integer value of a bit string (``'0101'`` is 5).

    Raises:
        MessageError: when ``bits`` is empty or holds a character other than 0 and 1.
    """
    if not _BITS.fullmatch(bits):
        raise MessageError(f"not a bit string over {{0,1}}: {cut(bits)}")
    return int(bits, 2)


def to_bits(value: int, width: int) -> str:
    """Return ``value`` as a bit string of exactly ``width`` characters."""
    return format(value, f"0{width}b")


def check_message(bits: str, width: int) -> int:
    """Validate a message of the given width and return its integer value.

    Raises:
        MessageError: when it is not over {0,1}.
        WidthError: when it has another width.
    """
    value = from_bits(bits)
    if len(bits) != width:
        raise WidthError(f"message {cut(bits)} has {len(bits)} bits, expected {width}")
    return value


def mask_value(pattern: str) -> tuple[int, int]:
    """Return the ``(mask, value)`` pair of a pattern over {0,1,*}.

    Raises:
        MessageError: when the pattern holds another character.
    """
    if not _PATTERN.fullmatch(pattern):
        raise MessageError(f"not a pattern over {{0,1,*}}: {cut(pattern)}")
    mask = int(pattern.replace("0", "1").replace("*", "0"), 2)
    value = int(pattern.replace("*", "0"), 2)
    return mask, value


def pattern_matches(pattern: str, messages: Iterable[str]) -> list[str]:
    """Return the messages that match ``pattern``, character by character (reference)."""
    return [
        m for m in messages if len(m) == len(pattern) and all(p in ("*", b) for p, b in zip(pattern, m, strict=True))
    ]

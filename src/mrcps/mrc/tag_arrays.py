"""The array side of :class:`~mrcps.mrc.tags.TagLayout`: the robot, kind and payload of many
messages at once, and many messages encoded from their parts.

Messages are arrays of ints: ``int64`` or ``uint64`` (a width of at most 64 bits) or Python ints
in an object array (any width); engine rows (2-D ``uint64``, most significant word first) too.
:class:`TagArrays` is a base of :class:`~mrcps.mrc.tags.TagLayout`, which holds the layout.

Examples:
    >>> import numpy as np
    >>> from mrcps.mrc.tags import TagLayout
    >>> layout = TagLayout(robots=3, payload=3)
    >>> layout.robots_of(np.array([0b1110100, 0b0000101])).tolist()
    [3, 0]
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from mrcps.message_list import rows_to_ints
from mrcps.mrc.segments import KIND_CODES, SECONDARY_BITS

__all__ = ["TagArrays"]


def _shift(a: np.ndarray, bits: int) -> np.ndarray:
    """``a >> bits`` for int64, uint64 or object arrays."""
    return np.asarray(a >> (np.uint64(bits) if a.dtype == np.uint64 else bits))


def _as(x: np.ndarray | int, dtype: type) -> np.ndarray:
    return np.asarray(x).astype(dtype)


class TagArrays:
    """Many messages at once, for a layout of ``payload`` payload bits (a base of
    :class:`~mrcps.mrc.tags.TagLayout`, which defines what these methods read)."""

    if TYPE_CHECKING:
        payload: int

        @property
        def width(self) -> int: ...

        @property
        def content_bits(self) -> int: ...

        def _check_addressing(self) -> None: ...

    # Messages are arrays of ints: int64 or uint64 (a width of at most 64 bits) or Python ints in
    # an object array (any width); engine rows (2-D uint64, most significant word first) too.

    @property
    def dtype(self) -> type:
        """The array type that holds this layout's messages: ``int64`` up to 62 bits, else ``object``."""
        return np.int64 if self.width <= 62 else object

    def tags_of(self, messages: np.ndarray | Sequence[int] | int) -> np.ndarray:
        """Each message's whole tag (primary and secondary, ``m >> k``), as ``int64`` (one message,
        or a condition's mask or value: a 0-d array)."""
        a = np.asarray(messages)
        if a.ndim == 2:  # engine rows
            words = a.shape[1]
            if self.payload >= 64 * (words - 1):  # the tag lies in the first word
                return np.asarray(a[:, 0] >> np.uint64(self.payload - 64 * (words - 1)), dtype=np.int64)
            return np.array([v >> self.payload for v in rows_to_ints(a)], dtype=np.int64)
        return np.asarray(_shift(a, self.payload), dtype=np.int64)

    def robots_of(self, messages: np.ndarray | Sequence[int]) -> np.ndarray:
        """Each message's primary tag, as ``int64``: its robot ``1..r``, or 0 for the global segment."""
        return np.asarray(self.tags_of(messages) >> SECONDARY_BITS)

    def kinds_of(self, messages: np.ndarray | Sequence[int]) -> np.ndarray:
        """Each message's secondary tag, as ``int64`` (:data:`KIND_CODES`; 0 in the global segment)."""
        return np.asarray(self.tags_of(messages) & 3)

    def payloads_of(self, messages: np.ndarray | Sequence[int]) -> np.ndarray:
        """Each message's payload (its low ``k`` bits), in the messages' own array type."""
        a = np.asarray(messages)
        low = (1 << self.payload) - 1
        return np.asarray(a & (np.uint64(low) if a.dtype == np.uint64 else low))

    def addressees_of(self, messages: np.ndarray | Sequence[int]) -> np.ndarray:
        """Each addressed message's addressee (the first ``i`` payload bits), as ``int64``."""
        self._check_addressing()
        return np.asarray(_shift(self.payloads_of(messages), self.content_bits), dtype=np.int64)

    def encode_many(self, robots: np.ndarray | int, kinds: np.ndarray | int, payloads: np.ndarray | int) -> np.ndarray:
        """Messages from their parts (elementwise, scalars broadcast), in :attr:`dtype`: robot 0 with
        kind 0 is the global segment. The parts are not checked: callers pass what they computed."""
        dt = self.dtype
        r, c, p = (_as(x, dt) for x in (robots, kinds, payloads))
        return np.asarray((r << (SECONDARY_BITS + self.payload)) | (c << self.payload) | p)

    def encode_addressed_many(
        self, senders: np.ndarray | int, addressees: np.ndarray | int, contents: np.ndarray | int
    ) -> np.ndarray:
        """Addressed messages (as :meth:`addressed` makes them) from their parts, elementwise: sender
        0 is the system supervisor (the global segment), ``1..r`` a robot (its posted-global one)."""
        self._check_addressing()
        s = np.asarray(senders)
        kind = np.where(s == 0, 0, KIND_CODES["posted-global"])
        a, c = (_as(x, self.dtype) for x in (addressees, contents))
        return self.encode_many(s, kind, (a << self.content_bits) | c)

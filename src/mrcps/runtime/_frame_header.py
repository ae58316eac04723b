"""The header every frame starts with, and what every kind of frame shares (internal to the runtime).

The header's layout is drawn in :mod:`mrcps.runtime.frames`; a batched post's candidates are the
structured array of :func:`cand_dtype` (:func:`candidate_array`).
"""

from __future__ import annotations

import functools
import struct
import zlib
from collections.abc import Sequence

import numpy as np

from mrcps.runtime.protocol import FrameError
from mrcps.selection import Candidate

__all__ = [
    "BATCH",
    "HEADER",
    "KIND_NAMES",
    "LIST",
    "MAGIC",
    "POST",
    "ROUTE",
    "VERSION",
    "cand_dtype",
    "candidate_array",
    "frame",
    "nonce_bytes",
    "read_header",
    "system_id",
    "words_of",
]

HEADER = struct.Struct("<4sBBHIqI8sHHII")
MAGIC, VERSION, LIST, POST, ROUTE, BATCH = b"MRCF", 2, 1, 2, 3, 4
KIND_NAMES = {LIST: "list", POST: "post", ROUTE: "routed list", BATCH: "batched post"}


def system_id(name: str) -> int:
    """The 32-bit system field of a header."""
    return zlib.crc32(name.encode("utf-8"))


def words_of(width: int) -> int:
    """Words (uint64) per message of ``width`` bits."""
    return max(1, -(-width // 64))


def nonce_bytes(nonce: str | None) -> bytes:
    """A session id (16 hex digits; ``None``: the supervisor) as the header's 8 bytes."""
    if nonce is None:
        return bytes(8)
    try:
        raw = bytes.fromhex(nonce)
    except ValueError:
        raw = b""
    if len(raw) != 8:
        raise ValueError(f"a session id is 16 hex digits, got {nonce!r}")
    return raw


def frame(
    kind: int, system: str, step: int, sender: int, nonce: str | None, width: int, count: int, body: bytes
) -> bytes:
    """A frame: the header (its checksum over ``body``), then ``body``."""
    head = HEADER.pack(
        MAGIC, VERSION, kind, 0, system_id(system), step, sender, nonce_bytes(nonce), width, words_of(width), count,
        zlib.crc32(body),
    )  # fmt: skip
    return head + body


@functools.lru_cache(maxsize=32)
def cand_dtype(words: int) -> np.dtype:
    """A batched post's candidates: message words (least significant first), priority, strength, order."""
    return np.dtype([("m", "<u8", (words,)), ("p", "<i8"), ("s", "<f8"), ("o", "<u8")])


def candidate_array(candidates: Sequence[Candidate], width: int) -> np.ndarray:
    """Candidates as the structured array a batched post carries (message words least
    significant first, priority, strength, order)."""
    words = words_of(width)
    arr = np.zeros(len(candidates), dtype=cand_dtype(words))
    if len(candidates):
        mask = (1 << 64) - 1
        if words == 1:
            arr["m"][:, 0] = [c.message for c in candidates]
        else:
            arr["m"] = [[(c.message >> (64 * w)) & mask for w in range(words)] for c in candidates]
        arr["p"] = [c.priority for c in candidates]
        arr["s"] = [c.strength for c in candidates]
        arr["o"] = [c.order for c in candidates]
    return arr


def read_header(payload: bytes, kind: int, system: str, width: int) -> tuple[int, int, str, int, bytes]:
    """Check a header; return step, sender, nonce (hex), count and the body."""
    if len(payload) < HEADER.size:
        raise FrameError(f"a frame of {len(payload)} bytes is shorter than its {HEADER.size}-byte header")
    magic, version, k, _, sys_id, step, sender, nonce, w, words, count, checksum = HEADER.unpack_from(payload)
    if magic != MAGIC or version != VERSION or k != kind:
        raise FrameError(f"not a version-{VERSION} {KIND_NAMES[kind]} frame")
    if sys_id != system_id(system):
        raise FrameError(f"a frame of another system (id {sys_id:#010x})")
    if w != width or words != words_of(width):
        raise FrameError(f"messages of {w} bits, the system's are {width}")
    body = payload[HEADER.size :]
    if zlib.crc32(body) != checksum:
        raise FrameError("checksum mismatch")
    return step, sender, nonce.hex(), count, body

"""Batched post frames: the posts of every robot a worker process hosts, in one frame.

The layout is drawn in :mod:`mrcps.runtime.frames` ("A batched post"); each section is signed by
its robot's session key, and the whole batch by a key made of all of them (:func:`batch_key`).
Re-exported by :mod:`mrcps.runtime.frames`.
"""

from __future__ import annotations

import hashlib
import hmac
import itertools
import struct
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from mrcps.limits import MAX_LABEL, MAX_LABELS
from mrcps.runtime._frame_header import BATCH, cand_dtype, candidate_array, frame, nonce_bytes, read_header, words_of
from mrcps.runtime.protocol import FrameError
from mrcps.selection import Candidate

__all__ = [
    "BATCH_TAG",
    "SECTION",
    "BatchColumns",
    "batch_key",
    "check_tag",
    "decode_batch_columns",
    "encode_batch",
    "encode_batch_array",
    "section_mac",
]

SECTION = struct.Struct("<Iq8sII16s")
BATCH_TAG = 16
"""Bytes of a batched post's own tag (the end of its body)."""


def section_mac(key: bytes, where: bytes) -> Any:
    """The keyed hash every section tag under session key ``key`` on key expression bytes
    ``where · 0x00`` starts from (key and key expression absorbed: copy it, then feed what the
    tag covers)."""
    mac = hashlib.blake2b(key=key, digest_size=16)
    mac.update(where)
    return mac


def encode_batch(
    system: str,
    step: int,
    worker: int,
    width: int,
    where: str,
    sections: Sequence[tuple[int, str, bytes, Sequence[Candidate], str]],
) -> bytes:
    """A batched post frame: per section (robot, session id, session key, candidates, labels
    joined by ``\n``), every candidate of the step in one array."""
    every = [c for section in sections for c in section[3]]
    heads = [(robot, nonce, key, len(cands), labels) for robot, nonce, key, cands, labels in sections]
    return encode_batch_array(system, step, worker, width, where, heads, candidate_array(every, width))


def encode_batch_array(
    system: str,
    step: int,
    worker: int,
    width: int,
    where: str,
    sections: Sequence[tuple[int, str, bytes, int, str | bytes]],
    candidates: np.ndarray,
    macs: dict[tuple[bytes, bytes], Any] | None = None,
) -> bytes:
    """A batched post frame from every section's candidates in one structured array
    (:func:`candidate_array`'s, sections in order): per section (robot, session id, session
    key, its number of candidates, labels joined by ``\n``, as text or UTF-8).

    ``macs`` ((key expression bytes, session key) → :func:`section_mac`), when given, keeps each
    session's keyed hash from one frame to the next (filled as needed; bound it by clearing)."""
    arr = np.ascontiguousarray(candidates, dtype=cand_dtype(words_of(width)))
    all_bytes, size = arr.tobytes(), arr.dtype.itemsize
    heads, label_parts, at = [], [], 0
    prefix = where.encode() + b"\0"
    macs = {} if macs is None else macs
    pack, blank = SECTION.pack, bytes(16)
    for robot, nonce, key, count, labels in sections:
        cand_bytes = all_bytes[at * size : (at + count) * size]
        label_bytes = labels if isinstance(labels, bytes) else labels.encode("utf-8")
        at += count
        head = pack(robot, step, nonce_bytes(nonce), count, len(label_bytes), blank)[:-16]
        mac = macs.get((prefix, key))
        if mac is None:
            mac = macs[prefix, key] = section_mac(key, prefix)
        h = mac.copy()
        h.update(head)
        h.update(cand_bytes)
        h.update(label_bytes)
        heads.append(head + h.digest())
        label_parts.append(label_bytes)
    if at != len(arr):
        raise ValueError(f"sections of {at} candidates in all, given {len(arr)}")
    body = b"".join(heads) + all_bytes + b"".join(label_parts)
    own = batch_key([robot for robot, _, _, _, _ in sections], [key for _, _, key, _, _ in sections])
    body += hashlib.blake2b(prefix + body, key=own, digest_size=BATCH_TAG).digest()
    return frame(BATCH, system, step, worker, None, width, len(sections), body)


def batch_key(robots: Sequence[int], keys: Sequence[bytes]) -> bytes:
    """The key of a batched post's own tag: BLAKE2b-256 of ``mrcps batch`` · 0x00 · every
    section's robot (uint32, little-endian) · every section's session key (32 bytes each), in
    section order."""
    h = hashlib.blake2b(b"mrcps batch\0", digest_size=32)
    h.update(np.asarray(robots, dtype="<u4").tobytes())
    h.update(b"".join(keys))
    return h.digest()


class BatchColumns(NamedTuple):
    """A batched post frame taken apart as columns, one entry per section (not yet checked
    against the sessions): :func:`decode_batch_columns`."""

    step: int
    worker: int
    robot: np.ndarray  # int64
    section_step: np.ndarray  # int64
    nonce: np.ndarray  # uint64: the session id's 8 bytes, big endian (its 16 hex digits' value)
    tag: list[bytes]
    start: list[int]  # where each section's candidates begin in ``candidates``
    stop: list[int]
    candidates: np.ndarray  # structured: every section's, in section order
    body: bytes
    cand_at: int  # where the candidates begin in ``body``
    label_bounds: list[int]  # count + 1: where each section's labels begin in ``body``

    def batch_signed(self, key: bytes, where: bytes) -> bool:
        """Whether the batch's own tag is right under ``key`` (:func:`batch_key` of its sections'
        robots and their live sessions' keys) for key expression bytes ``where · 0x00``: then
        every section is signed by its robot's session."""
        h = hashlib.blake2b(key=key, digest_size=BATCH_TAG)
        h.update(where)
        h.update(memoryview(self.body)[:-BATCH_TAG])
        return hmac.compare_digest(h.digest(), self.body[-BATCH_TAG:])

    def signed(self, i: int) -> bytes:
        """What section ``i``'s tag covers (after the key expression)."""
        size = self.candidates.dtype.itemsize
        body, at, cand_at = self.body, i * SECTION.size, self.cand_at
        return (
            body[at : at + SECTION.size - 16]
            + body[cand_at + self.start[i] * size : cand_at + self.stop[i] * size]
            + body[self.label_bounds[i] : self.label_bounds[i + 1]]
        )

    def tags_match(self, macs: Sequence[Any]) -> list[bool]:
        """Per section, whether its tag is right under ``macs[i]`` (:func:`section_mac` of the
        session key and the key expression, copied, not changed; ``None``: not checked, false)."""
        return [mac is not None and _tag_matches(mac, self.signed(i), self.tag[i]) for i, mac in enumerate(macs)]

    def all_labels(self) -> list[tuple[str, ...]] | None:
        """Every section's fired labels at once, when the batch's labels are all ASCII, fewer
        than 65,536 bytes in all and no run of them between newlines longer than 256 bytes (so
        every section is within the bounds of a post: at most 65,536 labels, of at most 256
        bytes); ``None`` otherwise (then take each section alone: :meth:`labels`)."""
        first = self.label_bounds[0]
        blob = self.body[first : self.label_bounds[-1]]
        if not blob.isascii() or len(blob) >= MAX_LABELS or max(map(len, blob.split(b"\n")), default=0) > MAX_LABEL:
            return None
        text, bounds = blob.decode("ascii"), self.label_bounds
        return [tuple(text[a - first : b - first].split("\n")) if b > a else () for a, b in itertools.pairwise(bounds)]

    def labels(self, i: int) -> tuple[str, ...]:
        """Section ``i``'s fired labels.

        Raises:
            FrameError: not UTF-8.
        """
        raw = self.body[self.label_bounds[i] : self.label_bounds[i + 1]]
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise FrameError(f"robot {int(self.robot[i])}'s fired labels are not UTF-8") from None
        return tuple(text.split("\n")) if text else ()


_SECTION_DTYPE = np.dtype(
    [("robot", "<u4"), ("step", "<i8"), ("nonce", ">u8"), ("c", "<u4"), ("l", "<u4"), ("tag", "V16")]
)


def decode_batch_columns(payload: bytes, system: str, width: int) -> BatchColumns:
    """A batched post frame as columns (every section's head at once, no object per section).

    Raises:
        FrameError: malformed, of another system or width, a wrong length or checksum.
    """
    step, worker, _, count, body = read_header(payload, BATCH, system, width)
    dtype = cand_dtype(words_of(width))
    if count * SECTION.size > len(body):
        raise FrameError(f"a batched post of {count} sections cannot fit in {len(body)} bytes")
    heads = np.frombuffer(body, dtype=_SECTION_DTYPE, count=count)
    nc, nl = heads["c"].astype(np.int64), heads["l"].astype(np.int64)
    stop = np.cumsum(nc)
    cand_at = count * SECTION.size
    label_at = cand_at + int(stop[-1] if count else 0) * dtype.itemsize
    label_bounds = np.concatenate([[label_at], label_at + np.cumsum(nl)]).astype(np.int64)
    if int(label_bounds[-1]) + BATCH_TAG != len(body):
        raise FrameError(f"a batched post announces {int(label_bounds[-1]) + BATCH_TAG} bytes, has {len(body)}")
    cands = np.frombuffer(body, dtype=dtype, offset=cand_at, count=int(stop[-1]) if count else 0)
    return BatchColumns(
        step, worker, heads["robot"].astype(np.int64), heads["step"].astype(np.int64),
        heads["nonce"].astype(np.uint64), heads["tag"].tolist(), (stop - nc).tolist(), stop.tolist(), cands, body,
        cand_at, label_bounds.tolist(),
    )  # fmt: skip


def check_tag(key: bytes, where: bytes, signed: bytes, tag: bytes) -> bool:
    """Whether ``tag`` is a section's tag of ``signed`` under session key ``key`` for the key
    expression bytes ``where · 0x00``."""
    return _tag_matches(section_mac(key, where), signed, tag)


def _tag_matches(mac: Any, signed: bytes, tag: bytes) -> bool:
    h = mac.copy()
    h.update(signed)
    return hmac.compare_digest(h.digest(), tag)

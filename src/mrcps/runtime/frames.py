"""Binary list and post frames (README, "Distributed runtime", "Frames on the wire").

Every step's list and every post travel as a compact binary body (inside the signed envelope of
:mod:`mrcps.runtime.session`); JSON stays where a human reads (joins, welcomes, the end summary).
All integers are little-endian. The header, 44 bytes:

======  =====  ===========================================================================
offset  bytes  field
======  =====  ===========================================================================
0       4      magic ``MRCF``
4       1      version (2)
5       1      kind: 1 list, 2 post, 3 routed list, 4 batched post
6       2      reserved (0)
8       4      system: CRC-32 of the system name (UTF-8)
12      8      step (signed)
20      4      sender: 0 the supervisor, k robot k
24      8      nonce: the sender's session id (16 hex digits as 8 bytes; zero for the supervisor)
32      2      width: bits per message
34      2      words per message: ``ceil(width / 64)``
36      4      count: messages (list) or candidates (post)
40      4      checksum: CRC-32 of everything after the header
======  =====  ===========================================================================

A **list** then holds ``count`` messages of ``words`` uint64 each, least significant word first.
A **post** holds ``count`` candidates of ``words`` uint64 (the message), int64 priority, float64
strength and uint64 order, then the fired labels: uint32 ``n`` and ``n`` times (uint16 length,
UTF-8 bytes).

A **routed list** (``route/<b>``, :func:`encode_route`) holds uint32 ``total``, the number of
messages on the whole list, then ``count`` messages as in a list: only those of the segments the
programs of batch ``b``'s robots read (:mod:`mrcps.mrc.routing`), in list order.

A **batched post** (``worker/<w>/post``, :func:`encode_batch`) carries the posts of ``count``
robots hosted by one worker process: ``count`` section heads of 44 bytes (robot uint32, step
int64, session id 8 bytes, candidates uint32 ``c``, label bytes uint32 ``l``, tag 16 bytes), then
every section's candidates (as in a post), then every section's fired labels (UTF-8, joined by
``\n``), sections in the same order. A section's tag is ``BLAKE2b-128(key=K_k, key expression ·
0x00 · section head without its tag · its candidates · its labels)`` (BLAKE2b's keyed mode, a
MAC) under robot ``k``'s session key: each robot's post is signed by its own session. The body
ends with the batch's own 16-byte tag, ``BLAKE2b-128(key=K_B, key expression · 0x00 ·
everything before it)``, whose key ``K_B`` (:func:`batch_key`) hashes every section's robot
and session key: only whoever holds every one of those keys can make it, so when it verifies
every section is signed (one MAC a batch), and when it does not each section is checked alone.
"""

from __future__ import annotations

import functools
import hashlib
import hmac
import itertools
import math
import struct
import zlib
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from mrcps.mrc.tags import TagLayout
from mrcps.runtime.postings import RobotPosting
from mrcps.runtime.protocol import FrameError
from mrcps.selection import Candidate

__all__ = [
    "HEADER",
    "SECTION",
    "BatchColumns",
    "bad_candidates",
    "cand_dtype",
    "candidate_array",
    "candidate_faults",
    "check_tag",
    "decode_batch_columns",
    "decode_list",
    "decode_post",
    "decode_route",
    "encode_batch",
    "encode_batch_array",
    "encode_list",
    "encode_post",
    "encode_route",
    "parse_post",
    "system_id",
    "validate_candidates",
]

HEADER = struct.Struct("<4sBBHIqI8sHHII")
SECTION = struct.Struct("<Iq8sII16s")
MAGIC, VERSION, LIST, POST, ROUTE, BATCH = b"MRCF", 2, 1, 2, 3, 4
BATCH_TAG = 16
"""Bytes of a batched post's own tag (the end of its body)."""
_TOTAL = struct.Struct("<I")
_KIND_NAMES = {LIST: "list", POST: "post", ROUTE: "routed list", BATCH: "batched post"}
_CAND_TAIL = struct.Struct("<qdQ")


def system_id(name: str) -> int:
    """The 32-bit system field of a header."""
    return zlib.crc32(name.encode("utf-8"))


def _words(width: int) -> int:
    return max(1, -(-width // 64))


def _pack_rows(values: Sequence[int], width: int) -> bytes:
    words = _words(width)
    if words == 1:
        return np.asarray(values, dtype=np.uint64).tobytes()
    mask = (1 << 64) - 1
    rows = [(v >> (64 * w)) & mask for v in values for w in range(words)]
    return np.asarray(rows, dtype=np.uint64).tobytes()


def _unpack_rows(buf: bytes, count: int, words: int) -> list[int]:
    flat = np.frombuffer(buf, dtype="<u8", count=count * words)
    if words == 1:
        return [int(v) for v in flat.tolist()]
    rows = flat.reshape(count, words).tolist()
    return [sum(int(w) << (64 * i) for i, w in enumerate(row)) for row in rows]


def _nonce(nonce: str | None) -> bytes:
    if nonce is None:
        return bytes(8)
    try:
        raw = bytes.fromhex(nonce)
    except ValueError:
        raw = b""
    if len(raw) != 8:
        raise ValueError(f"a session id is 16 hex digits, got {nonce!r}")
    return raw


def _frame(
    kind: int, system: str, step: int, sender: int, nonce: str | None, width: int, count: int, body: bytes
) -> bytes:
    head = HEADER.pack(
        MAGIC, VERSION, kind, 0, system_id(system), step, sender, _nonce(nonce), width, _words(width), count,
        zlib.crc32(body),
    )  # fmt: skip
    return head + body


def encode_list(system: str, step: int, width: int, messages: Sequence[int] | np.ndarray) -> bytes:
    """A list frame, of ints or of the engine's rows (most significant word first)."""
    if isinstance(messages, np.ndarray):
        body = np.ascontiguousarray(messages[:, ::-1], dtype="<u8").tobytes()
        return _frame(LIST, system, step, 0, None, width, len(messages), body)
    return _frame(LIST, system, step, 0, None, width, len(messages), _pack_rows(messages, width))


def encode_post(
    system: str, step: int, robot: int, nonce: str, width: int, candidates: Sequence[Candidate], fired: Sequence[str]
) -> bytes:
    """A post frame."""
    words = _words(width)
    mask = (1 << 64) - 1
    parts = []
    for c in candidates:
        parts.append(struct.pack(f"<{words}Q", *[(c.message >> (64 * w)) & mask for w in range(words)]))
        parts.append(_CAND_TAIL.pack(c.priority, c.strength, c.order))
    labels = [label.encode("utf-8") for label in fired]
    parts.append(struct.pack("<I", len(labels)))
    parts += [struct.pack("<H", len(b)) + b for b in labels]
    return _frame(POST, system, step, robot, nonce, width, len(candidates), b"".join(parts))


def encode_route(system: str, step: int, width: int, total: int, rows: np.ndarray) -> bytes:
    """A routed list frame: ``rows`` (uint64, one row of ``ceil(width / 64)`` words per message)
    out of a whole list of ``total`` messages."""
    # the engine's rows are most significant word first; the frame's words least significant first
    body = _TOTAL.pack(total) + np.ascontiguousarray(rows[:, ::-1], dtype="<u8").tobytes()
    return _frame(ROUTE, system, step, 0, None, width, len(rows), body)


def decode_route(payload: bytes, system: str, width: int) -> tuple[int, int, np.ndarray]:
    """A routed list frame's step, whole-list count and rows (``(count, words)`` uint64).

    Raises:
        FrameError: malformed, of another system or width, a wrong length or checksum.
    """
    step, sender, _, count, body = _header(payload, ROUTE, system, width)
    words = _words(width)
    if sender != 0 or len(body) != 4 + count * words * 8:
        raise FrameError(f"a routed list of {count} messages needs {4 + count * words * 8} bytes, has {len(body)}")
    (total,) = _TOTAL.unpack_from(body)
    if total < count:
        raise FrameError(f"a routed list of {count} messages out of {total}")
    rows = np.frombuffer(body, dtype="<u8", offset=4, count=count * words).reshape(count, words)
    top = width - 64 * (words - 1)
    if count and top < 64 and int(rows[:, -1].max()) >> top:
        raise FrameError(f"a list message wider than {width} bits")
    # the frame's words are least significant first; the engine's rows are most significant first
    return step, total, np.ascontiguousarray(rows[:, ::-1]).astype(np.uint64)


@functools.lru_cache(maxsize=32)
def cand_dtype(words: int) -> np.dtype:
    return np.dtype([("m", "<u8", (words,)), ("p", "<i8"), ("s", "<f8"), ("o", "<u8")])


def section_mac(key: bytes, where: bytes) -> Any:
    """The keyed hash every section tag under session key ``key`` on key expression bytes
    ``where · 0x00`` starts from (key and key expression absorbed: copy it, then feed what the
    tag covers)."""
    mac = hashlib.blake2b(key=key, digest_size=16)
    mac.update(where)
    return mac


def candidate_array(candidates: Sequence[Candidate], width: int) -> np.ndarray:
    """Candidates as the structured array a batched post carries (message words least
    significant first, priority, strength, order)."""
    words = _words(width)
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
    arr = np.ascontiguousarray(candidates, dtype=cand_dtype(_words(width)))
    all_bytes, size = arr.tobytes(), arr.dtype.itemsize
    heads, label_parts, at = [], [], 0
    prefix = where.encode() + b"\0"
    macs = {} if macs is None else macs
    pack, blank = SECTION.pack, bytes(16)
    for robot, nonce, key, count, labels in sections:
        cand_bytes = all_bytes[at * size : (at + count) * size]
        label_bytes = labels if isinstance(labels, bytes) else labels.encode("utf-8")
        at += count
        head = pack(robot, step, _nonce(nonce), count, len(label_bytes), blank)[:-16]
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
    return _frame(BATCH, system, step, worker, None, width, len(sections), body)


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
        if not blob.isascii() or len(blob) >= 1 << 16 or max(map(len, blob.split(b"\n")), default=0) > 256:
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
    step, worker, _, count, body = _header(payload, BATCH, system, width)
    dtype = cand_dtype(_words(width))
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


#: why a candidate is refused, in the order the rules are checked (0: it is not)
ROBOT, WIDTH, OWNER, STRENGTH, PRIORITY, ORDER = range(1, 7)


def candidate_faults(cands: np.ndarray, robots: np.ndarray | int, layout: TagLayout) -> np.ndarray:
    """Per candidate (``robots``: each one's poster, or one robot for all), the first rule it breaks,
    as ``int8`` (0: none; :data:`ROBOT` … :data:`ORDER`, the order the rules are checked in): a robot
    in 1..r, a message of the system's width, in a segment its robot may write (the ownership table,
    :meth:`~mrcps.mrc.tags.TagLayout.writable`), a finite strength, a priority in ``[-2**62, 2**62)``,
    an order naming one of its robot's productions (``order >> 32 == k - 1``). All candidates at
    once; messages of more than 64 bits are checked one by one."""
    n, width = len(cands), layout.width
    fault = np.zeros(n, dtype=np.int8)
    if not n:
        return fault
    robot = np.broadcast_to(np.asarray(robots, dtype=np.int64), (n,))
    known = (robot >= 1) & (robot <= layout.robots)
    if cands["m"].shape[1] == 1:
        m = cands["m"][:, 0]
        wide = (m >> np.uint64(width)) != 0 if width < 64 else np.zeros(n, dtype=np.bool_)
        owned = layout.writable("robot", robot, m)
    else:
        messages = [sum(int(w) << (64 * j) for j, w in enumerate(row)) for row in cands["m"].tolist()]
        wide = np.array([v >> width != 0 for v in messages], dtype=np.bool_)
        owned = np.array(
            [
                ok and layout.refusal("robot", k, v) is None
                for k, v, ok in zip(robot.tolist(), messages, known.tolist(), strict=True)
            ],
            dtype=np.bool_,
        )
    rules = (
        (~known, ROBOT),
        (wide, WIDTH),
        (~owned, OWNER),
        (~np.isfinite(cands["s"]), STRENGTH),
        ((cands["p"] < -(1 << 62)) | (cands["p"] >= 1 << 62), PRIORITY),
        ((cands["o"] >> np.uint64(32)).astype(np.int64) != robot - 1, ORDER),
    )
    for broken, code in reversed(rules):  # the first rule broken is the one kept
        fault[broken] = code
    return fault


def bad_candidates(cands: np.ndarray, robots: np.ndarray, layout: TagLayout) -> np.ndarray:
    """Per candidate of a whole batch (``robots``: each one's poster), whether it breaks a rule of
    :func:`candidate_faults` (all at once: one pass for every robot of a worker)."""
    return np.asarray(candidate_faults(cands, robots, layout) != 0, dtype=np.bool_)


def validate_candidates(cands: np.ndarray, robot: int, layout: TagLayout) -> None:
    """Check a section's candidates as :func:`parse_post` does, all at once (the rules of
    :func:`candidate_faults`, what :func:`bad_candidates` flags, with the reason).

    Raises:
        FrameError: naming the first rule broken (for ownership, by the first candidate breaking it).
    """
    if not 1 <= robot <= layout.robots:
        raise FrameError(f"unknown robot id {robot} (the system has 1..{layout.robots})")
    fault = candidate_faults(cands, robot, layout)
    if not fault.any():
        return
    code = int(fault[fault > 0].min())
    if code == WIDTH:
        raise FrameError(f"a candidate is not a {layout.width}-bit message")
    if code == OWNER:
        row = cands["m"][int(np.argmax(fault == code))].tolist()
        raise FrameError(layout.refusal("robot", robot, sum(int(w) << (64 * j) for j, w in enumerate(row))) or "")
    what = {
        STRENGTH: "strength must be a finite number",
        PRIORITY: "priority must be an integer in [-2**62, 2**62)",
        ORDER: "order is not one of its productions",
    }
    raise FrameError(f"robot {robot}: a candidate's {what[code]}")


def _header(payload: bytes, kind: int, system: str, width: int) -> tuple[int, int, str, int, bytes]:
    """Check a header; return step, sender, nonce (hex), count and the body."""
    if len(payload) < HEADER.size:
        raise FrameError(f"a frame of {len(payload)} bytes is shorter than its {HEADER.size}-byte header")
    magic, version, k, _, sys_id, step, sender, nonce, w, words, count, checksum = HEADER.unpack_from(payload)
    if magic != MAGIC or version != VERSION or k != kind:
        raise FrameError(f"not a version-{VERSION} {_KIND_NAMES[kind]} frame")
    if sys_id != system_id(system):
        raise FrameError(f"a frame of another system (id {sys_id:#010x})")
    if w != width or words != _words(width):
        raise FrameError(f"messages of {w} bits, the system's are {width}")
    body = payload[HEADER.size :]
    if zlib.crc32(body) != checksum:
        raise FrameError("checksum mismatch")
    return step, sender, nonce.hex(), count, body


def decode_list(payload: bytes, system: str, width: int) -> tuple[int, list[int]]:
    """A list frame's step and messages.

    Raises:
        FrameError: malformed, of another system or width, a wrong length or checksum.
    """
    step, sender, _, count, body = _header(payload, LIST, system, width)
    words = _words(width)
    if sender != 0 or len(body) != count * words * 8:
        raise FrameError(f"a list of {count} messages needs {count * words * 8} bytes, has {len(body)}")
    values = _unpack_rows(body, count, words)
    if any(v >> width for v in values):
        raise FrameError(f"a list message wider than {width} bits")
    return step, values


def decode_post(payload: bytes, system: str, width: int) -> tuple[int, int, str, list[Candidate], list[str]]:
    """A post frame's step, sender, nonce, candidates and fired labels (not yet validated for ownership).

    Raises:
        FrameError: malformed, of another system or width, a wrong length or checksum.
    """
    step, sender, nonce, count, body = _header(payload, POST, system, width)
    words = _words(width)
    size = words * 8 + _CAND_TAIL.size
    end = count * size
    if len(body) < end + 4:
        raise FrameError(f"a post of {count} candidates needs at least {end + 4} bytes, has {len(body)}")
    cands = []
    for i in range(count):
        off = i * size
        message = sum(w << (64 * j) for j, w in enumerate(struct.unpack_from(f"<{words}Q", body, off)))
        priority, strength, order = _CAND_TAIL.unpack_from(body, off + words * 8)
        cands.append(Candidate(message, priority, strength, order))
    (n,) = struct.unpack_from("<I", body, end)
    if 2 * n > len(body) - end - 4:
        raise FrameError(f"{n} fired labels cannot fit in {len(body) - end - 4} bytes")
    pos, labels = end + 4, []
    for _ in range(n):
        if pos + 2 > len(body):
            raise FrameError("fired labels cut short")
        (length,) = struct.unpack_from("<H", body, pos)
        raw = body[pos + 2 : pos + 2 + length]
        if len(raw) != length:
            raise FrameError("fired labels cut short")
        try:
            labels.append(raw.decode("utf-8"))
        except UnicodeDecodeError:
            raise FrameError("a fired label is not UTF-8") from None
        pos += 2 + length
    if pos != len(body):
        raise FrameError(f"{len(body) - pos} bytes after the fired labels")
    return step, sender, nonce, cands, labels


def parse_post(
    payload: bytes, *, system: str, key_robot: int, expected_step: int, nonce: str | None, layout: TagLayout
) -> RobotPosting:
    """Validate robot ``key_robot``'s post frame for ``expected_step`` and return it.

    Every candidate must be a message of the system's width that the robot may write (the
    ownership table, :data:`~mrcps.mrc.tags.SEGMENT_WRITERS`: its own internal, control and
    posted-global segments; never its external segment, which only its camera's image processor
    writes, nor the global one, the supervisor's and the outside world's, paper §3.2); its
    ``order`` must name one of the robot's own productions (``order >> 32 == k - 1``) and its
    strength be finite.

    Raises:
        FrameError: naming what is wrong.
    """
    step, robot, frame_nonce, cands, fired = decode_post(payload, system, layout.width)
    if robot != key_robot:
        raise FrameError(f"a post on robot {key_robot}'s key claims to come from robot {robot}")
    if nonce is None or frame_nonce != nonce:
        raise FrameError(f"not from the live processor of robot {robot} (unknown session {frame_nonce})")
    if step != expected_step:
        raise FrameError(f"{'stale' if step < expected_step else 'future'} step {step} (expected {expected_step})")
    if len(fired) > 1 << 16 or any(len(x) > 256 for x in fired):
        raise FrameError("too many or too long fired labels")
    width = layout.width
    if not 1 <= robot <= layout.robots:
        raise FrameError(f"unknown robot id {robot} (the system has 1..{layout.robots})")
    for c in cands:
        bits = format(c.message, f"0{width}b")
        if c.message >> width:
            raise FrameError(f"candidate {c.message:#x} is not a {width}-bit message")
        refused = layout.refusal("robot", robot, c.message)
        if refused is not None:
            raise FrameError(refused)
        if not math.isfinite(c.strength):
            raise FrameError(f"strength of {bits} must be a finite number")
        if not -(1 << 62) <= c.priority < 1 << 62:
            raise FrameError(f"priority of {bits} must be an integer in [-2**62, 2**62)")
        if c.order >> 32 != robot - 1:
            raise FrameError(f"candidate {bits} has order {c.order}, not one of robot {robot}'s productions")
    return RobotPosting(tuple(cands), tuple(fired))

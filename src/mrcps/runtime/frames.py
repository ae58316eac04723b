"""Binary list and post frames (README, "Distributed runtime", "Frames on the wire").

The header and what every frame shares are in :mod:`mrcps.runtime._frame_header`, batched posts in
:mod:`mrcps.runtime.batch_frames`, the rules a post's candidates keep in
:mod:`mrcps.runtime.postings`; this module re-exports them.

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

import struct
from collections.abc import Sequence

import numpy as np

from mrcps.limits import MAX_LABEL, MAX_LABELS
from mrcps.mrc.tags import TagLayout
from mrcps.runtime._frame_header import (
    HEADER,
    LIST,
    POST,
    ROUTE,
    cand_dtype,
    candidate_array,
    frame,
    read_header,
    system_id,
    words_of,
)
from mrcps.runtime.batch_frames import (
    BATCH_TAG,
    SECTION,
    BatchColumns,
    batch_key,
    check_tag,
    decode_batch_columns,
    encode_batch,
    encode_batch_array,
    section_mac,
)
from mrcps.runtime.postings import (
    OWNER,
    PRIORITY,
    STRENGTH,
    WIDTH,
    RobotPosting,
    bad_candidates,
    candidate_faults,
    validate_candidates,
)
from mrcps.runtime.protocol import FrameError
from mrcps.selection import Candidate

__all__ = [
    "BATCH_TAG",
    "HEADER",
    "SECTION",
    "BatchColumns",
    "bad_candidates",
    "batch_key",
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
    "section_mac",
    "system_id",
    "validate_candidates",
]

_TOTAL = struct.Struct("<I")
_CAND_TAIL = struct.Struct("<qdQ")


def _pack_rows(values: Sequence[int], width: int) -> bytes:
    words = words_of(width)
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


def encode_list(system: str, step: int, width: int, messages: Sequence[int] | np.ndarray) -> bytes:
    """A list frame, of ints or of the engine's rows (most significant word first)."""
    if isinstance(messages, np.ndarray):
        body = np.ascontiguousarray(messages[:, ::-1], dtype="<u8").tobytes()
        return frame(LIST, system, step, 0, None, width, len(messages), body)
    return frame(LIST, system, step, 0, None, width, len(messages), _pack_rows(messages, width))


def encode_post(
    system: str, step: int, robot: int, nonce: str, width: int, candidates: Sequence[Candidate], fired: Sequence[str]
) -> bytes:
    """A post frame."""
    words = words_of(width)
    mask = (1 << 64) - 1
    parts = []
    for c in candidates:
        parts.append(struct.pack(f"<{words}Q", *[(c.message >> (64 * w)) & mask for w in range(words)]))
        parts.append(_CAND_TAIL.pack(c.priority, c.strength, c.order))
    labels = [label.encode("utf-8") for label in fired]
    parts.append(struct.pack("<I", len(labels)))
    parts += [struct.pack("<H", len(b)) + b for b in labels]
    return frame(POST, system, step, robot, nonce, width, len(candidates), b"".join(parts))


def encode_route(system: str, step: int, width: int, total: int, rows: np.ndarray) -> bytes:
    """A routed list frame: ``rows`` (uint64, one row of ``ceil(width / 64)`` words per message)
    out of a whole list of ``total`` messages."""
    # the engine's rows are most significant word first; the frame's words least significant first
    body = _TOTAL.pack(total) + np.ascontiguousarray(rows[:, ::-1], dtype="<u8").tobytes()
    return frame(ROUTE, system, step, 0, None, width, len(rows), body)


def decode_route(payload: bytes, system: str, width: int) -> tuple[int, int, np.ndarray]:
    """A routed list frame's step, whole-list count and rows (``(count, words)`` uint64).

    Raises:
        FrameError: malformed, of another system or width, a wrong length or checksum.
    """
    step, sender, _, count, body = read_header(payload, ROUTE, system, width)
    words = words_of(width)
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


def decode_list(payload: bytes, system: str, width: int) -> tuple[int, list[int]]:
    """A list frame's step and messages.

    Raises:
        FrameError: malformed, of another system or width, a wrong length or checksum.
    """
    step, sender, _, count, body = read_header(payload, LIST, system, width)
    words = words_of(width)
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
    step, sender, nonce, count, body = read_header(payload, POST, system, width)
    words = words_of(width)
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
    if len(fired) > MAX_LABELS or any(len(x) > MAX_LABEL for x in fired):
        raise FrameError("too many or too long fired labels")
    if not 1 <= robot <= layout.robots:
        raise FrameError(f"unknown robot id {robot} (the system has 1..{layout.robots})")
    fault = candidate_faults(candidate_array(cands, layout.width), robot, layout)
    if fault.any():  # the first candidate breaking a rule, and the first rule it breaks
        first = int(np.argmax(fault != 0))
        raise FrameError(_fault_reason(cands[first], int(fault[first]), robot, layout))
    return RobotPosting(tuple(cands), tuple(fired))


def _fault_reason(c: Candidate, fault: int, robot: int, layout: TagLayout) -> str:
    """Why :func:`parse_post` refuses candidate ``c`` of robot ``robot``, which breaks rule ``fault``
    of :func:`~mrcps.runtime.postings.candidate_faults`."""
    width = layout.width
    bits = format(c.message, f"0{width}b")
    if fault == WIDTH:
        return f"candidate {c.message:#x} is not a {width}-bit message"
    if fault == OWNER:
        return layout.refusal("robot", robot, c.message) or ""
    if fault == STRENGTH:
        return f"strength of {bits} must be a finite number"
    if fault == PRIORITY:
        return f"priority of {bits} must be an integer in [-2**62, 2**62)"
    return f"candidate {bits} has order {c.order}, not one of robot {robot}'s productions"

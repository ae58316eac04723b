"""Binary list and post frames (README, "Distributed runtime", "Frames on the wire").

Every step's list and every post travel as a compact binary body (inside the signed envelope of
:mod:`mrcps.runtime.session`); JSON stays where a human reads (joins, welcomes, the end summary).
All integers are little-endian. The header, 44 bytes:

======  =====  ===========================================================================
offset  bytes  field
======  =====  ===========================================================================
0       4      magic ``MRCF``
4       1      version (1)
5       1      kind: 1 list, 2 post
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
"""

from __future__ import annotations

import math
import struct
import zlib
from collections.abc import Sequence

import numpy as np

from mrcps.mrc.system import RobotPosting
from mrcps.mrc.tags import TagLayout
from mrcps.runtime.protocol import FrameError
from mrcps.selection import Candidate

__all__ = ["HEADER", "decode_list", "decode_post", "encode_list", "encode_post", "parse_post", "system_id"]

HEADER = struct.Struct("<4sBBHIqI8sHHII")
MAGIC, VERSION, LIST, POST = b"MRCF", 1, 1, 2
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


def encode_list(system: str, step: int, width: int, messages: Sequence[int]) -> bytes:
    """A list frame."""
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


def _header(payload: bytes, kind: int, system: str, width: int) -> tuple[int, int, str, int, bytes]:
    """Check a header; return step, sender, nonce (hex), count and the body."""
    if len(payload) < HEADER.size:
        raise FrameError(f"a frame of {len(payload)} bytes is shorter than its {HEADER.size}-byte header")
    magic, version, k, _, sys_id, step, sender, nonce, w, words, count, checksum = HEADER.unpack_from(payload)
    if magic != MAGIC or version != VERSION or k != kind:
        raise FrameError(f"not a version-{VERSION} {'list' if kind == LIST else 'post'} frame")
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

    Every candidate must be a message of the system's width inside the robot's own segments or
    the global segment (tag ownership), and not in the robot's external segment, which only its
    camera's image processor writes (paper §3.2); its ``order`` must name one of the robot's own
    productions (``order >> 32 == k - 1``) and its strength be finite.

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
    own = (layout.segment(robot), layout.segment())
    external = layout.segment(robot, "external")
    width = layout.width
    for c in cands:
        bits = format(c.message, f"0{width}b")
        if c.message >> width:
            raise FrameError(f"candidate {c.message:#x} is not a {width}-bit message")
        if not any(s.contains(c.message) for s in own):
            raise FrameError(f"robot {robot} may not post {bits}: only its own segments and the global one")
        if external.contains(c.message):
            raise FrameError(
                f"robot {robot} may not post {bits} in its external segment: "
                "only the camera's image processor writes there (paper §3.2)"
            )
        if not math.isfinite(c.strength):
            raise FrameError(f"strength of {bits} must be a finite number")
        if not -(1 << 62) <= c.priority < 1 << 62:
            raise FrameError(f"priority of {bits} must be an integer in [-2**62, 2**62)")
        if c.order >> 32 != robot - 1:
            raise FrameError(f"candidate {bits} has order {c.order}, not one of robot {robot}'s productions")
    return RobotPosting(tuple(cands), tuple(fired))

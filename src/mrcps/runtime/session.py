"""Session keys and signed frames of the distributed runtime (README, "Distributed runtime").

A robot processor and the supervisor agree on a per-session key at join with a Diffie-Hellman
exchange over the 2048-bit MODP group of RFC 3526 (group 14): each side sends only its public
value, so no secret ever crosses the network. Every frame of a session then carries a
MAC tag under that key, bound to the key expression it is published on:

* a robot's frame (``post``, a rejoin): ``tag (32 bytes) || body``;
* a supervisor's frame (``list``, ``end``, ``cmd``, ``welcome``, ``notice``): ``count (u32, big
  endian) || count x (robot u32 || tag, 16 bytes) || body``, one tag per live robot, sorted by
  robot, so a robot processor verifies its own entry and no robot can forge a frame another
  robot accepts.

``tag = HMAC-SHA256(key, key_expression || 0x00 || body)`` for a robot's frame; for a supervisor's,
``tag = BLAKE2b-128(key=key, BLAKE2b-256(key_expression || 0x00 || body))`` (BLAKE2b's keyed
mode is a MAC, RFC 7693): the body is hashed once however many robots it is signed for (a list
for 1,024 robots is hashed once, not 1,024 times), which is as strong as long as BLAKE2b-256 is
collision resistant.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import re
import secrets
import struct
from collections.abc import Mapping
from pathlib import Path

from mrcps.errors import ConfigError
from mrcps.files import read_text
from mrcps.limits import MAX_SMALL_FILE_BYTES
from mrcps.runtime.protocol import FrameError

__all__ = [
    "DH_PRIME",
    "KeyPair",
    "SignedFrame",
    "open_robot_frame",
    "open_supervisor_frame",
    "read_public",
    "robot_frame",
    "supervisor_frame",
]

DH_PRIME = int(
    "FFFFFFFFFFFFFFFFC90FDAA22168C234C4C6628B80DC1CD129024E088A67CC74020BBEA63B139B22514A08798E3404DD"
    "EF9519B3CD3A431B302B0A6DF25F14374FE1356D6D51C245E485B576625E7EC6F44C42E9A637ED6B0BFF5CB6F406B7ED"
    "EE386BFB5A899FA5AE9F24117C4B1FE649286651ECE45B3DC2007CB8A163BF0598DA48361C55D39A69163FA8FD24CF5F"
    "83655D23DCA3AD961C62F356208552BB9ED529077096966D670C354E4ABC9804F1746C08CA18217C32905E462E36CE3B"
    "E39E772C180E86039B2783A2EC07A28FB5C55DF06F4C52C9DE2BCBF6955817183995497CEA956AE515D2261898FA0510"
    "15728E5A8AACAA68FFFFFFFFFFFFFFFF",
    16,
)
_GENERATOR = 2
_PUBLIC_HEX = 512  # hex digits of a public value
ROBOT_TAG = 32
SUPERVISOR_TAG = 16
_ENTRY = struct.Struct(">I16s")


class KeyPair:
    """One side's Diffie-Hellman secret and public value (a fresh one per session, or the
    supervisor's long-term one that robots pin with ``--supervisor-key``)."""

    def __init__(self, secret: int | None = None) -> None:
        self._secret = secrets.randbits(256) | (1 << 255) if secret is None else secret
        self.public = pow(_GENERATOR, self._secret, DH_PRIME)

    @classmethod
    def load_or_create(cls, path: Path) -> KeyPair:
        """The key pair whose secret is in ``path`` (created, mode 0600, with ``path.pub`` beside it,
        when missing): the supervisor's long-term key.

        Raises:
            ConfigError: unreadable, or not a secret of this format.
        """
        if not path.exists():
            pair = cls()
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(f"{pair._secret:064x}\n")
            path.with_name(path.name + ".pub").write_text(pair.public_hex + "\n", encoding="utf-8")
            return pair
        text = read_text(path, "supervisor key", MAX_SMALL_FILE_BYTES, option="--key").strip()
        if not re.fullmatch(r"[0-9a-f]{64}", text) or int(text, 16) < 2:
            raise ConfigError(f"--key: {path} is not a supervisor key (64 hex digits)")
        return cls(int(text, 16))

    @property
    def public_hex(self) -> str:
        """The public value as fixed-width hex (what goes on the wire)."""
        return format(self.public, f"0{_PUBLIC_HEX}x")

    def derive(self, purpose: str) -> bytes:
        """A 32-byte secret for ``purpose`` (``"mrcps-checkpoint"``: the key checkpoints are signed
        with), derived from the secret by HMAC-SHA256, so it reveals nothing of the secret itself."""
        secret = self._secret.to_bytes(32, "big")
        return hmac.new(secret, b"mrcps-derived\0" + purpose.encode(), hashlib.sha256).digest()

    def session_key(self, other_hex: object, context: str) -> bytes:
        """The shared key with the side whose public value is ``other_hex``, bound to ``context``.

        Raises:
            FrameError: ``other_hex`` is not a valid public value of the group.
        """
        if not isinstance(other_hex, str) or len(other_hex) != _PUBLIC_HEX:
            raise FrameError("a key exchange needs a 512-digit hex public value")
        try:
            other = int(other_hex, 16)
        except ValueError:
            raise FrameError("a key exchange needs a 512-digit hex public value") from None
        if not 2 <= other <= DH_PRIME - 2:
            raise FrameError("a key exchange public value outside the group")
        shared = pow(other, self._secret, DH_PRIME).to_bytes(256, "big")
        return hashlib.sha256(b"mrcps-session\0" + context.encode() + b"\0" + shared).digest()


def _tag(key: bytes, where: str, body: bytes) -> bytes:
    return hmac.new(key, where.encode() + b"\0" + body, hashlib.sha256).digest()


def robot_frame(key: bytes, where: str, body: bytes) -> bytes:
    """A robot processor's frame for key expression ``where``."""
    return _tag(key, where, body) + body


def open_robot_frame(key: bytes | None, where: str, payload: bytes) -> bytes:
    """The body of a robot's frame, checked against the session ``key``.

    Raises:
        FrameError: too short or a wrong tag (not from the live session).
    """
    if len(payload) < ROBOT_TAG:
        raise FrameError(f"a frame of {len(payload)} bytes is shorter than its {ROBOT_TAG}-byte tag")
    body = payload[ROBOT_TAG:]
    if key is None or not hmac.compare_digest(payload[:ROBOT_TAG], _tag(key, where, body)):
        raise FrameError("bad tag: not signed by the live session")
    return body


def _digest(where: str, body: bytes) -> bytes:
    return hashlib.blake2b(where.encode() + b"\0" + body, digest_size=32).digest()


def _supervisor_tag(key: bytes, digest: bytes) -> bytes:
    # keyed BLAKE2b (RFC 7693's MAC mode): one pass, about 3x cheaper than an HMAC-SHA256 here,
    # which matters with a tag per robot per step
    return hashlib.blake2b(digest, key=key, digest_size=SUPERVISOR_TAG).digest()


def supervisor_frame(keys: Mapping[int, bytes], where: str, body: bytes) -> bytes:
    """A supervisor's frame for key expression ``where``, tagged for each robot of ``keys``."""
    digest = _digest(where, body)
    parts = [struct.pack(">I", len(keys))]
    parts += [_ENTRY.pack(k, _supervisor_tag(keys[k], digest)) for k in sorted(keys)]
    parts.append(body)
    return b"".join(parts)


def open_supervisor_frame(robot: int, key: bytes | None, where: str, payload: bytes) -> bytes:
    """The body of a supervisor's frame, if it carries a good tag for ``robot`` under ``key``.

    Raises:
        FrameError: malformed, no entry for ``robot``, or a wrong tag.
    """
    frame = _parsed(where, payload)
    if robot not in frame.tags:
        raise FrameError(f"a supervisor frame without a tag for robot {robot}")
    if not frame.signed_for(robot, key):
        raise FrameError("bad tag: not signed by the supervisor of this session")
    return frame.body


class SignedFrame:
    """A supervisor's frame taken apart once for the many robots of a worker: each robot checks
    its own tag (:meth:`signed_for`) against the one digest of the body.

    Raises:
        FrameError: malformed.
    """

    def __init__(self, where: str, payload: bytes) -> None:
        if len(payload) < 4:
            raise FrameError("a supervisor frame needs its tag count")
        (count,) = struct.unpack_from(">I", payload)
        start = 4 + count * _ENTRY.size
        if start > len(payload):
            raise FrameError(f"a supervisor frame announces {count} tags but has {len(payload)} bytes")
        self.tags = dict(_ENTRY.iter_unpack(payload[4:start]))
        self.body = payload[start:]
        self._digest = _digest(where, self.body)

    def signed_for(self, robot: int, key: bytes | None) -> bool:
        """Whether the frame carries a good tag for ``robot`` under session key ``key``."""
        tag = self.tags.get(robot)
        return key is not None and tag is not None and hmac.compare_digest(tag, _supervisor_tag(key, self._digest))


_PARSED: dict[tuple[str, bytes], SignedFrame] = {}


def _parsed(where: str, payload: bytes) -> SignedFrame:
    """``SignedFrame(where, payload)``, taken apart once for the many robots of a worker that each
    receive it (the end of a run for 1,024 robots is one frame with 1,024 tags)."""
    frame = _PARSED.get((where, payload))
    if frame is None:
        frame = SignedFrame(where, payload)
        if len(_PARSED) >= 16:
            _PARSED.clear()
        _PARSED[(where, payload)] = frame
    return frame


def read_public(path: Path) -> str:
    """A pinned supervisor public value (the ``.pub`` file ``--key`` writes).

    Raises:
        ConfigError: unreadable or malformed.
    """
    text = read_text(path, "supervisor public key", MAX_SMALL_FILE_BYTES, option="--supervisor-key").strip()
    if not re.fullmatch(r"[0-9a-f]{512}", text):
        raise ConfigError(f"--supervisor-key: {path} is not a supervisor public key (512 hex digits)")
    return text

"""Keys and frames of the distributed runtime (documented in README, "Distributed runtime").

All keys live under ``mrcps/<system>/``; bodies are UTF-8 JSON objects inside signed frames
(:mod:`mrcps.runtime.session`); ``<k>`` is always canonical (:func:`canonical_id`):

================================  ==========  ==================================================
key                               from        body
================================  ==========  ==================================================
``list``                          supervisor  a binary list frame, the whole list (for observers)
``route/<b>``                     supervisor  a binary routed list frame: batch ``b``'s segments
``worker/<b>/post``               a worker    a binary batched post frame, a section per robot
``cmd/<b>``                       supervisor  ``{"step": t, "robots": {"k": {"commands", "refused"}}}``
``robot/<k>/join``                robot k     ``{"robot": k, "nonce": N, "program": bool, "dh": PUB,
                                              "previous": N0 | null, "batch": b}``
``robot/<k>/welcome``             supervisor  ``{"robot": k, "nonce": N, "accepted": bool, "reason": …,
                                              "dh": PUB, "supervisor": ID, "name", "robots",
                                              "payload", "programs": [text…], "policy", "bid",
                                              "step_timeout"}``
``robot/<k>/post``                robot k     a binary post frame (:mod:`mrcps.runtime.frames`)
``robot/<k>/notice``              supervisor  ``{"robot": k, "nonce": N, "reason": …}`` (session ended)
``end``                           supervisor  ``{"step": t, "metrics": {...}}``
``alive/<k>/<N>``                 robot k     liveliness token while the processor lives
``supervisor/<ID>``               supervisor  liveliness token while the supervisor lives
================================  ==========  ==================================================

A post for step ``t`` answers list ``t - 1``.
"""

from __future__ import annotations

import builtins
import json
import re
from dataclasses import dataclass
from typing import Any

from mrcps.errors import FrameError

__all__ = ["MAX_FRAME", "FrameError", "Keys", "canonical_id", "decode", "encode", "short"]

MAX_FRAME = 16 << 20
"""The largest frame accepted, in bytes (a list of 1,024 robots' messages is far smaller)."""
_CANONICAL = re.compile(r"[1-9][0-9]{0,8}")


@dataclass(frozen=True)
class Keys:
    """The key expressions of one system."""

    system: str

    def __post_init__(self) -> None:
        if not self.system or any(c in self.system for c in "/*$#? "):
            raise FrameError(f"system name {self.system!r} must be one key chunk (no '/', '*', spaces)")

    def key(self, *parts: object) -> str:
        """``mrcps/<system>/<parts…>``."""
        return "/".join(["mrcps", self.system, *map(str, parts)])

    @property
    def list(self) -> str:
        """Where the supervisor publishes the current list."""
        return self.key("list")

    @property
    def end(self) -> str:
        """Where the supervisor announces the end of a run."""
        return self.key("end")

    def robot(self, k: int | str, what: str) -> str:
        """``mrcps/<system>/robot/<k>/<what>``."""
        return self.key("robot", k, what)

    def alive(self, k: int | str, nonce: str) -> str:
        """A robot processor's liveliness token."""
        return self.key("alive", k, nonce)

    def published_by(self, k: int) -> builtins.list[str]:  # ``list`` is a key here
        """The key expressions robot k's processor publishes on (and the only ones user ``robot<k>``
        may, with ``--users``): its join and post, its worker batch's post (with ``--users`` a
        process hosts one robot, so its batch is ``k``) and its liveliness tokens.

        Examples:
            >>> Keys("s").published_by(3)
            ['mrcps/s/robot/3/join', 'mrcps/s/robot/3/post', 'mrcps/s/worker/3/post', 'mrcps/s/alive/3/*']
        """
        return [self.robot(k, "join"), self.robot(k, "post"), self.key("worker", k, "post"), self.key("alive", k, "*")]


def encode(obj: dict[str, Any]) -> bytes:
    """A frame's bytes."""
    return json.dumps(obj, separators=(",", ":")).encode("utf-8")


def canonical_id(text: str) -> int | None:
    """The robot id a key chunk names, if it is written canonically (``2``, never ``02`` or ``+2``).

    Key parsing and the access-control rules both go through this, so they always agree.

    Examples:
        >>> canonical_id("2"), canonical_id("02"), canonical_id("2 "), canonical_id("0")
        (2, None, None, None)
    """
    return int(text) if _CANONICAL.fullmatch(text) else None


def short(text: object, limit: int = 80) -> str:
    """``repr(text)`` cut to ``limit`` characters (refusal lines never echo a whole frame)."""
    r = repr(text)
    return r if len(r) <= limit else f"{r[: limit - 1]}…({len(r)} chars)"


def decode(payload: bytes) -> dict[str, Any]:
    """A frame's object. Total: any bytes give an object or a :class:`FrameError`, never another
    exception (integers of thousands of digits, deep nesting and oversized frames are refused).

    Raises:
        FrameError: not UTF-8 JSON of an object, or too large.
    """
    if not isinstance(payload, bytes | bytearray | memoryview):
        raise FrameError("a frame must be bytes")
    if len(payload) > MAX_FRAME:
        raise FrameError(f"a frame of {len(payload)} bytes is over the {MAX_FRAME}-byte limit")
    try:
        obj = json.loads(bytes(payload).decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:  # JSONDecodeError, and ints over Python's digit limit
        raise FrameError(f"not a UTF-8 JSON frame ({exc.__class__.__name__})") from None
    except RecursionError:
        raise FrameError("not a frame: nested too deeply") from None
    if not isinstance(obj, dict):
        raise FrameError("a frame must be a JSON object")
    return obj

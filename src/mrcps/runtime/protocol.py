"""Keys and frames of the distributed runtime (documented in README, "Distributed runtime").

All keys live under ``mrcps/<system>/``; bodies are UTF-8 JSON objects inside signed frames
(:mod:`mrcps.runtime.session`); ``<k>`` is always canonical (:func:`canonical_id`):

================================  ==========  ==================================================
key                               from        body
================================  ==========  ==================================================
``list``                          supervisor  ``{"step": t, "width": W, "messages": [bits…]}``
``robot/<k>/join``                robot k     ``{"robot": k, "nonce": N, "program": bool, "dh": PUB,
                                              "previous": N0 | null}``
``robot/<k>/welcome``             supervisor  ``{"robot": k, "nonce": N, "accepted": bool, "reason": …,
                                              "dh": PUB, "supervisor": ID, "name", "robots",
                                              "payload", "programs": [text…], "policy", "bid",
                                              "step_timeout"}``
``robot/<k>/post``                robot k     ``{"step": t, "robot": k, "nonce": N, "fired": [labels],
                                              "candidates": [[bits, priority, strength, order]…]}``
``robot/<k>/cmd``                 supervisor  ``{"step": t, "commands": [...], "refused": [...]}``
``robot/<k>/notice``              supervisor  ``{"robot": k, "nonce": N, "reason": …}`` (session ended)
``end``                           supervisor  ``{"step": t, "metrics": {...}}``
``alive/<k>/<N>``                 robot k     liveliness token while the processor lives
``supervisor/<ID>``               supervisor  liveliness token while the supervisor lives
================================  ==========  ==================================================

A post for step ``t`` answers list ``t - 1``.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from typing import Any

from mrcps.errors import MrcpsError
from mrcps.mrc.system import RobotPosting
from mrcps.mrc.tags import TagLayout
from mrcps.selection import Candidate

__all__ = ["MAX_FRAME", "FrameError", "Keys", "canonical_id", "decode", "encode", "parse_post", "short"]

MAX_FRAME = 16 << 20
"""The largest frame accepted, in bytes (a list of 1,024 robots' messages is far smaller)."""
_CANONICAL = re.compile(r"[1-9][0-9]{0,8}")


class FrameError(MrcpsError, ValueError):
    """A network frame that is refused: malformed, stale, or not the sender's to send."""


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


def encode(obj: dict[str, Any]) -> bytes:
    """A frame's bytes."""
    return json.dumps(obj, separators=(",", ":")).encode("utf-8")


def canonical_id(text: str) -> int | None:
    """The robot id a key chunk names, if it is written canonically (``2``, never ``02`` or ``+2``).

    Key parsing and the access-control rules both go through this, so they always agree.

    Example:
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


def _int(v: Any, what: str, lo: int = -(1 << 62), hi: int = 1 << 62) -> int:
    if type(v) is not int or not lo <= v < hi:
        raise FrameError(f"{what} must be an integer in [{lo}, {hi}), got {short(v)}")
    return v


def parse_post(
    obj: dict[str, Any], *, key_robot: int, expected_step: int, nonce: str | None, layout: TagLayout
) -> RobotPosting:
    """Validate robot ``key_robot``'s post for ``expected_step`` and return it.

    Every candidate must be a message of the system's width over {0,1} inside the robot's own
    segments or the global segment (tag ownership), and not in the robot's external segment,
    which only its camera's image processor writes (paper §3.2).

    Raises:
        FrameError: naming what is wrong.
    """
    if set(obj) != {"step", "robot", "nonce", "fired", "candidates"}:
        raise FrameError("a post needs exactly step, robot, nonce, fired and candidates")
    robot = _int(obj["robot"], "robot")
    if robot != key_robot:
        raise FrameError(f"a post on robot {key_robot}'s key claims to come from robot {robot}")
    if nonce is None or obj["nonce"] != nonce:
        raise FrameError(f"not from the live processor of robot {robot} (unknown session {short(obj['nonce'], 40)})")
    step = _int(obj["step"], "step")
    if step != expected_step:
        raise FrameError(f"{'stale' if step < expected_step else 'future'} step {step} (expected {expected_step})")
    fired = obj["fired"]
    if not isinstance(fired, list) or not all(isinstance(x, str) and len(x) <= 256 for x in fired):
        raise FrameError("fired must be a list of labels")
    cands = obj["candidates"]
    if not isinstance(cands, list) or len(cands) > 1 << 16:
        raise FrameError("candidates must be a list (of at most 65,536)")
    out = []
    own = (layout.segment(robot), layout.segment())
    external = layout.segment(robot, "external")
    for c in cands:
        if not (isinstance(c, list) and len(c) == 4):
            raise FrameError("a candidate is [bits, priority, strength, order]")
        bits, priority, strength, order = c
        if not isinstance(bits, str) or len(bits) != layout.width or set(bits) - {"0", "1"}:
            raise FrameError(f"candidate {short(bits)} is not a {layout.width}-bit message")
        if not any(s.contains(bits) for s in own):
            raise FrameError(f"robot {robot} may not post {bits}: only its own segments and the global one")
        if external.contains(bits):
            raise FrameError(
                f"robot {robot} may not post {bits} in its external segment: "
                "only the camera's image processor writes there (paper §3.2)"
            )
        if isinstance(strength, bool) or not isinstance(strength, int | float) or not math.isfinite(strength):
            raise FrameError(f"strength of {bits} must be a finite number")
        order = _int(order, "order", 0, 1 << 63)
        if order >> 32 != robot - 1:
            raise FrameError(f"candidate {bits} has order {order}, not one of robot {robot}'s productions")
        out.append(Candidate(int(bits, 2), _int(priority, "priority"), float(strength), order))
    return RobotPosting(tuple(out), tuple(fired))

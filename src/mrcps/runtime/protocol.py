"""Keys and frames of the distributed runtime (documented in README, "Distributed runtime").

All keys live under ``mrcps/<system>/``; payloads are UTF-8 JSON objects:

================================  ==========  ==================================================
key                               from        payload
================================  ==========  ==================================================
``list``                          supervisor  ``{"step": t, "width": W, "messages": [bits…]}``
``robot/<k>/join``                robot k     ``{"robot": k, "nonce": N, "program": bool}``
``robot/<k>/welcome``             supervisor  ``{"robot": k, "nonce": N, "accepted": bool, "reason": …,
                                              "name", "robots", "payload", "programs": [text…]}``
``robot/<k>/post``                robot k     ``{"step": t, "robot": k, "nonce": N, "fired": [labels],
                                              "candidates": [[bits, priority, strength, order]…]}``
``robot/<k>/cmd``                 supervisor  ``{"step": t, "commands": [...], "refused": [...]}``
``end``                           supervisor  ``{"step": t, "metrics": {...}}``
``alive/<k>/<N>``                 robot k     liveliness token while the processor lives
================================  ==========  ==================================================

A post for step ``t`` answers list ``t - 1``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

from mrcps.errors import MrcpsError
from mrcps.mrc.system import RobotPosting
from mrcps.mrc.tags import TagLayout
from mrcps.selection import Candidate

__all__ = ["FrameError", "Keys", "decode", "encode", "parse_post"]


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


def decode(payload: bytes) -> dict[str, Any]:
    """A frame's object.

    Raises:
        FrameError: not UTF-8 JSON of an object.
    """
    try:
        obj = json.loads(payload.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FrameError(f"not a UTF-8 JSON frame ({exc.__class__.__name__})") from None
    if not isinstance(obj, dict):
        raise FrameError("a frame must be a JSON object")
    return obj


def _int(v: Any, what: str) -> int:
    if type(v) is not int:
        raise FrameError(f"{what} must be an integer, got {v!r}")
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
        raise FrameError(f"not from the live processor of robot {robot} (unknown nonce)")
    step = _int(obj["step"], "step")
    if step != expected_step:
        raise FrameError(f"{'stale' if step < expected_step else 'future'} step {step} (expected {expected_step})")
    fired = obj["fired"]
    if not isinstance(fired, list) or not all(isinstance(x, str) for x in fired):
        raise FrameError("fired must be a list of labels")
    cands = obj["candidates"]
    if not isinstance(cands, list):
        raise FrameError("candidates must be a list")
    out = []
    own = (layout.segment(robot), layout.segment())
    external = layout.segment(robot, "external")
    for c in cands:
        if not (isinstance(c, list) and len(c) == 4):
            raise FrameError("a candidate is [bits, priority, strength, order]")
        bits, priority, strength, order = c
        if not isinstance(bits, str) or len(bits) != layout.width or set(bits) - {"0", "1"}:
            raise FrameError(f"candidate {bits!r} is not a {layout.width}-bit message")
        if not any(s.contains(bits) for s in own):
            raise FrameError(f"robot {robot} may not post {bits}: only its own segments and the global one")
        if external.contains(bits):
            raise FrameError(
                f"robot {robot} may not post {bits} in its external segment: "
                "only the camera's image processor writes there (paper §3.2)"
            )
        if isinstance(strength, bool) or not isinstance(strength, int | float) or not math.isfinite(strength):
            raise FrameError(f"strength of {bits} must be a finite number")
        out.append(Candidate(int(bits, 2), _int(priority, "priority"), float(strength), _int(order, "order")))
    return RobotPosting(tuple(out), tuple(fired))

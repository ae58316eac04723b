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
from mrcps.limits import MAX_FRAME, MAX_ROBOT_IDS

__all__ = [
    "MAX_FRAME",
    "MAX_ROBOT_IDS",
    "FrameError",
    "Keys",
    "canonical_id",
    "decode",
    "encode",
    "robot_ids",
    "robot_of_user",
    "short",
]

_CANONICAL = re.compile(r"[1-9][0-9]{0,8}")
_ROBOT_USER = re.compile(r"robot([0-9]+)")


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

    def robot_of(self, key: str, what: str = "robot", robots: int | None = None) -> int | None:
        """The robot (or worker batch) ``k`` a key ``mrcps/<system>/<what>/<k>/<x>`` names: ``None``
        unless the key has that shape, ``k`` is canonical (:func:`canonical_id`) and, with
        ``robots``, at most ``robots``. The one parser of ids out of keys.

        Args:
            key: a key expression (as a subscription or liveliness watch delivers it).
            what: its third chunk: ``robot``, ``worker`` or ``alive``.
            robots: the system's robot count, when ids past it name nothing.

        Examples:
            >>> keys = Keys("s")
            >>> keys.robot_of("mrcps/s/robot/3/post"), keys.robot_of("mrcps/s/robot/03/post")
            (3, None)
            >>> keys.robot_of("mrcps/s/worker/2/post", "worker"), keys.robot_of("mrcps/s/robot/9/join", robots=4)
            (2, None)
            >>> keys.robot_of("mrcps/t/robot/3/post"), keys.robot_of("mrcps/s/robot/3")
            (None, None)
        """
        parts = key.split("/")
        if len(parts) != 5 or parts[0] != "mrcps" or parts[1] != self.system or parts[2] != what:
            return None
        k = canonical_id(parts[3])
        return k if k is not None and (robots is None or k <= robots) else None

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


def robot_ids(text: str) -> list[int]:
    """The robot ids a reference names: ``K``, ``A-B`` or a comma-separated mix, each id canonical,
    none repeated, at most :data:`MAX_ROBOT_IDS`.

    Raises:
        ValueError: not such a reference (the message says what is expected).

    Examples:
        >>> robot_ids("3"), robot_ids("1-4"), robot_ids("1,3,5-7")
        ([3], [1, 2, 3, 4], [1, 3, 5, 6, 7])
        >>> robot_ids("02")
        Traceback (most recent call last):
        ValueError: expected robot ids like 3, 1-64 or 1,3,5-8, got '02'
    """
    out: list[int] = []
    for part in text.split(","):
        lo, sep, hi = part.partition("-")
        a, b = canonical_id(lo), canonical_id(hi) if sep else canonical_id(lo)
        if a is None or b is None or b < a:
            raise ValueError(f"expected robot ids like 3, 1-64 or 1,3,5-8, got {text!r}")
        out += range(a, b + 1)
        if len(out) > MAX_ROBOT_IDS:
            raise ValueError(f"at most {MAX_ROBOT_IDS:,} robots in one process")
    if len(set(out)) != len(out):
        raise ValueError(f"robot ids repeat in {text!r}")
    return out


def robot_of_user(user: str) -> tuple[bool, int | None]:
    """Whether a user name has the form ``robot<digits>``, and the robot it names canonically.

    With access control, user ``robot<k>`` is robot k's processor; ``robot01`` or ``robot0`` has the
    form but names no robot (key parsing would read another id); any other name is an observer.

    Examples:
        >>> robot_of_user("robot3"), robot_of_user("robot03"), robot_of_user("observer")
        ((True, 3), (True, None), (False, None))
    """
    number = _ROBOT_USER.fullmatch(user)
    return (number is not None, canonical_id(number[1]) if number is not None else None)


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

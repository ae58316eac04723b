"""Internal: the segments of the message list and who writes each (paper §3.2), for :mod:`mrcps.mrc.tags`.

The secondary tags, the segment kinds, :class:`Segment`, and the one ownership table
(:data:`SEGMENT_WRITERS`) with the refusals worded from it (:func:`refusal`) and checked for many
messages at once (:func:`writable`). :mod:`mrcps.mrc.tags` re-exports every public name, and
:class:`~mrcps.mrc.tags.TagLayout`'s ``may_write``, ``refusal`` and ``writable`` call these.

Examples:
    >>> writes("camera", "external"), writes("robot", "external")
    (True, False)
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from mrcps.bits import from_bits, mask_value
from mrcps.errors import ConfigError, cut

if TYPE_CHECKING:
    from mrcps.mrc.tags import TagLayout

__all__ = [
    "KINDS",
    "KIND_CODES",
    "SECONDARY",
    "SECONDARY_BITS",
    "SEGMENT_WRITERS",
    "WRITERS",
    "Segment",
    "refusal",
    "writable",
    "writes",
]

#: Bits of the secondary tag (the paper's "2 bits are required by the secondary tag").
SECONDARY_BITS = 2
#: Secondary tags by segment kind.
SECONDARY = {"external": "00", "internal": "01", "control": "10", "posted-global": "11"}
#: Every segment kind; ``global`` has no robot.
KINDS = ("global", "external", "internal", "control", "posted-global")
#: segment kinds by secondary tag
KIND_OF = {v: k for k, v in SECONDARY.items()}
#: Secondary tags as numbers (what the array methods of :class:`TagLayout` take and give); the
#: global segment is robot 0 with code 0.
KIND_CODES = {kind: int(bits, 2) for kind, bits in SECONDARY.items()}

#: Who may write each segment kind (paper §3.2); for a robot's kinds, the writer is robot ``k``'s
#: own (its camera, its productions). This table is the only place the rule is written.
SEGMENT_WRITERS: dict[str, str] = {
    "global": "supervisor",
    "external": "camera",
    "internal": "robot",
    "control": "robot",
    "posted-global": "robot",
}
#: The writers, and who they are.
WRITERS: dict[str, str] = {
    "supervisor": "the system supervisor and the outside world",
    "camera": "the robot's camera's image processor",
    "robot": "the robot's productions",
}
#: per writer, a lookup by secondary tag: may it write robot ``k``'s segment with that tag?
_ROBOT_KINDS = {w: np.array([SEGMENT_WRITERS[KIND_OF[format(t, "02b")]] == w for t in range(4)]) for w in WRITERS}


def writes(writer: str, kind: str) -> bool:
    """Whether ``writer`` writes segments of ``kind`` (its own robot's, for a robot's kinds).

    Raises:
        ConfigError: an unknown writer or kind.
    """
    if writer not in WRITERS:
        raise ConfigError(f"unknown writer {writer!r}: expected one of {', '.join(WRITERS)}")
    if kind not in SEGMENT_WRITERS:
        raise ConfigError(f"unknown segment kind {kind!r}: expected one of {', '.join(KINDS)}")
    return SEGMENT_WRITERS[kind] == writer


def _scope(writer: str, robot: int | None) -> str:
    """What ``writer`` writes, in words (from :data:`SEGMENT_WRITERS`)."""
    own = [k for k in KINDS if k != "global" and SEGMENT_WRITERS[k] == writer]
    parts = [*(["the global segment"] if SEGMENT_WRITERS["global"] == writer else [])]
    if own:
        names = own[0] if len(own) == 1 else ", ".join(own[:-1]) + " and " + own[-1]
        parts.append(f"robot {robot}'s {names} segment{'s' if len(own) > 1 else ''}")
    return " and ".join(parts)


@dataclass(frozen=True)
class Segment:
    """One segment of the message list.

    Attributes:
        name: ``global`` or ``robot<j>.<kind>`` (``robot<j>`` for a whole robot).
        robot: the robot index, or ``None`` for the global segment.
        kind: one of :data:`KINDS`, or ``robot`` for all of one robot's messages.
        pattern: the segment as a {0,1,*} pattern.
    """

    name: str
    robot: int | None
    kind: str
    pattern: str

    @property
    def mask(self) -> int:
        """Bits the segment fixes."""
        return mask_value(self.pattern)[0]

    @property
    def value(self) -> int:
        """Their values: a message ``m`` is in the segment when ``m & mask == value``."""
        return mask_value(self.pattern)[1]

    def contains(self, message: str | int) -> bool:
        """Whether a message lies in this segment."""
        v = from_bits(message) if isinstance(message, str) else message
        mask, value = mask_value(self.pattern)
        return v & mask == value

    def select(self, messages: Iterable[str]) -> list[str]:
        """The messages of this segment, selected with the mask (in the given order)."""
        mask, value = mask_value(self.pattern)
        return [m for m in messages if int(m, 2) & mask == value]

    def to_json(self) -> dict[str, object]:
        """``{"name", "robot", "kind", "pattern"}``."""
        return {"name": self.name, "robot": self.robot, "kind": self.kind, "pattern": self.pattern}


def refusal(layout: TagLayout, writer: str, robot: int | None, message: str | int) -> str | None:
    """Why ``writer`` (of robot ``robot``; ``None`` for the supervisor) may not write
    ``message``, in one line, or ``None`` when it may.

    Raises:
        ConfigError: an unknown writer, or a robot index outside 1..r for a camera or robot.
    """
    if writer not in WRITERS:
        raise ConfigError(f"unknown writer {writer!r}: expected one of {', '.join(WRITERS)}")
    if writer != "supervisor" and (robot is None or not 1 <= robot <= layout.robots):
        raise ConfigError(f"robot index {robot} is outside 1..{layout.robots}")
    v = from_bits(message) if isinstance(message, str) else message
    if 0 <= v < 1 << layout.width:  # allowed: answered before any text is built
        tag = v >> layout.payload
        owner, secondary_value = tag >> SECONDARY_BITS, tag & 3
        if owner == 0 and secondary_value == 0 and writes(writer, "global"):
            return None
        if 0 < owner <= layout.robots and owner == robot and writes(writer, KIND_OF[format(secondary_value, "02b")]):
            return None
    who = "the supervisor" if writer == "supervisor" else f"robot {robot}" + ("'s camera" if writer == "camera" else "")
    bits = format(v, f"0{layout.width}b") if v >= 0 else str(v)
    if not 0 <= v < 1 << layout.width:
        return f"{who} may not post {cut(bits)}: not a {layout.width}-bit message"
    tag = v >> layout.payload
    owner, secondary = tag >> SECONDARY_BITS, format(tag & 3, "02b")
    if owner == 0:
        if secondary != "00":
            return f"{who} may not post {bits}: it is in no segment (primary tag 0, secondary {secondary})"
        if writes(writer, "global"):
            return None
        return (
            f"{who} may not post {bits} in the global segment: only {WRITERS['supervisor']} write there "
            "(paper §3.2); a robot's global messages go in its posted-global segment (secondary tag 11)"
        )
    if owner > layout.robots:
        return f"{who} may not post {bits}: primary tag {owner} names no robot (1..{layout.robots})"
    kind = KIND_OF[secondary]
    if owner == robot and writes(writer, kind):
        return None
    if owner == robot and kind == "external":
        return (
            f"{who} may not post {bits} in its external segment: only the camera's image processor "
            "writes there (paper §3.2)"
        )
    return f"{who} may not post {bits} in robot {owner}'s {kind} segment: {who} writes only {_scope(writer, robot)}"


def writable(layout: TagLayout, writer: str, robots: np.ndarray | int | None, messages: np.ndarray) -> np.ndarray:
    """:meth:`TagLayout.may_write` for many messages of ``layout`` at once (one pass of array
    operations; :meth:`TagLayout.writable`).

    Args:
        layout: the system's tag layout.
        writer: a key of :data:`WRITERS`.
        robots: each message's robot (an int array, or one int for all; ``None`` for the supervisor).
        messages: ``uint64`` messages (the system's width must be at most 64 bits).

    Raises:
        ConfigError: an unknown writer, or a width above 64 bits.
    """
    if writer not in WRITERS:
        raise ConfigError(f"unknown writer {writer!r}: expected one of {', '.join(WRITERS)}")
    if layout.width > 64:
        raise ConfigError(f"writable() takes messages of at most 64 bits; the system's are {layout.width}")
    m = np.asarray(messages, dtype=np.uint64)
    tag = layout.tags_of(m)
    owner = tag >> SECONDARY_BITS
    ok = (tag == 0) if writes(writer, "global") else np.zeros(m.shape, dtype=np.bool_)
    if robots is not None:
        ok |= (
            (owner == np.asarray(robots, dtype=np.int64))
            & (owner >= 1)
            & (owner <= layout.robots)
            & _ROBOT_KINDS[writer][tag & 3]
        )
    if layout.width < 64:
        ok &= (m >> np.uint64(layout.width)) == 0
    return np.asarray(ok, dtype=np.bool_)

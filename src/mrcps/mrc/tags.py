"""Message tags: segmenting the shared message list (paper §3.2).

For ``r`` robots and ``k`` payload bits a message is ``i + 2 + k`` bits wide, with
``i = ceil(log2(r + 1))``:

* a **primary tag** of ``i`` bits: 0 for the global segment, ``j`` for robot ``j``;
* a **secondary tag** of 2 bits: ``00`` external, ``01`` internal, ``10`` control,
  ``11`` global messages posted by that robot (the paper's spare ``11`` tag);
* the **payload**, ``k`` bits.

The global segment's tag is ``0…0`` (``i + 2`` bits). Each segment is a
:class:`Segment`: a {0,1,*} pattern and a mask/value pair that selects its
messages, as the paper's bit masks do.

**Addressed messages** (the paper's "message addressing"): robot ``j`` addresses
robot ``k`` by posting in its own posted-global segment with ``k``'s primary tag in
the first ``i`` payload bits (0 addresses every robot); the rest of the payload is
the content.

Example:
    >>> layout = TagLayout(robots=3, payload=3)
    >>> layout.primary_bits, layout.width
    (2, 7)
    >>> layout.segment(3).pattern        # all of robot 3's messages
    '11*****'
    >>> layout.segment(3, "control").pattern
    '1110***'
    >>> layout.encode(3, "control", "100")
    '1110100'
    >>> layout.decode("1110100")
    Decoded(robot=3, kind='control', payload='100', addressee=None)
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass

from mrcps.bits import from_bits, mask_value
from mrcps.errors import ConfigError, MessageError, WidthError
from mrcps.limits import MAX_ROBOTS, MAX_WIDTH

__all__ = ["KINDS", "SECONDARY", "SECONDARY_BITS", "Decoded", "Segment", "TagLayout"]

#: Bits of the secondary tag (the paper's "2 bits are required by the secondary tag").
SECONDARY_BITS = 2
#: Secondary tags by segment kind.
SECONDARY = {"external": "00", "internal": "01", "control": "10", "posted-global": "11"}
#: Every segment kind; ``global`` has no robot.
KINDS = ("global", "external", "internal", "control", "posted-global")
_KIND_OF = {v: k for k, v in SECONDARY.items()}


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


@dataclass(frozen=True)
class Decoded:
    """A message taken apart: its segment and payload.

    ``addressee`` reads the first ``i`` payload bits of a posted-global or global message as the
    addressee tag (the addressed-message layout); it means nothing for other messages.
    """

    robot: int | None
    kind: str
    payload: str
    addressee: int | None = None


@dataclass(frozen=True)
class TagLayout:
    """The tag layout for ``robots`` robots and ``payload`` payload bits.

    Raises:
        ConfigError: fewer than one robot, or fewer than one payload bit; more than
            :data:`~mrcps.limits.MAX_ROBOTS` robots, or a width over :data:`~mrcps.limits.MAX_WIDTH`.
    """

    robots: int
    payload: int

    def __post_init__(self) -> None:
        if self.robots < 1:
            raise ConfigError(f"a multi-robot system needs at least one robot, got {self.robots}")
        if self.payload < 1:
            raise ConfigError(f"the payload needs at least one bit, got {self.payload}")
        if self.robots > MAX_ROBOTS:
            raise ConfigError(f"at most {MAX_ROBOTS} robots (the limit MAX_ROBOTS), got {self.robots}")
        if self.width > MAX_WIDTH:
            raise ConfigError(
                f"the width {self.width} ({self.tag_bits} tag bits + payload {self.payload}) "
                f"exceeds the limit MAX_WIDTH = {MAX_WIDTH}"
            )

    @property
    def primary_bits(self) -> int:
        """``i = ceil(log2(r + 1))``."""
        return max(1, self.robots.bit_length()) if self.robots else 1

    @property
    def secondary_bits(self) -> int:
        """Always 2."""
        return 2

    @property
    def tag_bits(self) -> int:
        """``i + 2``."""
        return self.primary_bits + 2

    @property
    def width(self) -> int:
        """``i + 2 + k``."""
        return self.tag_bits + self.payload

    def primary(self, robot: int) -> str:
        """Robot ``robot``'s primary tag (``0`` is the global segment's)."""
        if not 0 <= robot <= self.robots:
            raise ConfigError(f"robot index {robot} is outside 1..{self.robots}")
        return format(robot, f"0{self.primary_bits}b")

    def segment(self, robot: int | None = None, kind: str | None = None) -> Segment:
        """A segment: ``segment()`` is global, ``segment(j)`` all of robot ``j``, ``segment(j, kind)`` one kind.

        Raises:
            ConfigError: an unknown kind or robot index.
        """
        stars = "*" * self.payload
        if robot is None or kind == "global":
            if robot is not None:
                raise ConfigError("the global segment belongs to no robot")
            return Segment("global", None, "global", "0" * self.tag_bits + stars)
        if robot < 1:
            raise ConfigError(f"robot index {robot} is outside 1..{self.robots}")
        tag = self.primary(robot)
        if kind is None:
            return Segment(f"robot{robot}", robot, "robot", tag + "**" + stars)
        if kind not in SECONDARY:
            raise ConfigError(f"unknown segment kind {kind!r}: expected one of {', '.join(KINDS)}")
        return Segment(f"robot{robot}.{kind}", robot, kind, tag + SECONDARY[kind] + stars)

    def segments(self) -> Iterator[Segment]:
        """The global segment, then each robot's four segments."""
        yield self.segment()
        for j in range(1, self.robots + 1):
            for kind in SECONDARY:
                yield self.segment(j, kind)

    def encode(self, robot: int | None, kind: str, payload: str) -> str:
        """A message of a segment; ``robot=None`` (or kind ``global``) is the global segment.

        Raises:
            WidthError: a payload of another width.
            MessageError: a payload not over {0,1}.
        """
        if len(payload) != self.payload:
            raise WidthError(f"payload {payload!r} has {len(payload)} bits, expected {self.payload}")
        from_bits(payload)
        return self.segment(robot, kind).pattern[: self.tag_bits] + payload

    def encode_padded(self, robot: int | None, kind: str, payload: str) -> str:
        """:meth:`encode` for a payload narrower than the system's, padded with 0 bits at the end.

        This is how a camera written for a narrower program posts into a wider system (the
        paper: "pad the external messages with dummy features").

        Raises:
            WidthError: a payload wider than the system's.
        """
        if len(payload) > self.payload:
            raise WidthError(f"payload {payload!r} has {len(payload)} bits, more than the system's {self.payload}")
        return self.encode(robot, kind, payload.ljust(self.payload, "0"))

    def decode(self, message: str) -> Decoded:
        """Take a message apart.

        Raises:
            WidthError: a message of another width.
            MessageError: a message in no segment (primary tag 0 with a non-zero secondary tag,
                or a primary tag above ``r``).
        """
        if len(message) != self.width:
            raise WidthError(f"message {message!r} has {len(message)} bits, expected {self.width}")
        from_bits(message)
        robot = int(message[: self.primary_bits], 2)
        secondary = message[self.primary_bits : self.tag_bits]
        payload = message[self.tag_bits :]
        if robot == 0:
            if secondary != "00":
                raise MessageError(f"message {message!r}: primary tag 0 is the global segment, whose tag is all 0")
            to = int(payload[: self.primary_bits], 2) if self.payload >= self.primary_bits else None
            return Decoded(None, "global", payload, to)
        if robot > self.robots:
            raise MessageError(f"message {message!r}: primary tag {robot} names no robot (1..{self.robots})")
        kind = _KIND_OF[secondary]
        addressee = None
        if kind == "posted-global" and self.payload >= self.primary_bits:
            addressee = int(payload[: self.primary_bits], 2)
        return Decoded(robot, kind, payload, addressee)

    # addressed messages -------------------------------------------------------------------------

    @property
    def content_bits(self) -> int:
        """Payload bits left for content in an addressed message."""
        return self.payload - self.primary_bits

    def _check_addressing(self) -> None:
        if self.content_bits < 0:
            raise ConfigError(
                f"addressed messages need a payload of at least {self.primary_bits} bits (the addressee tag), "
                f"got {self.payload}"
            )

    def addressed(self, sender: int | None, addressee: int | None, content: str | None = None) -> str:
        """An addressed message (``content`` given) or pattern (``content=None``; ``None`` tags mean any).

        ``addressee=0`` addresses every robot. ``sender=0`` is the system supervisor, whose
        addressed messages live in the global segment (``0…0`` tag, then the addressee).

        Raises:
            ConfigError: a payload too narrow for the addressee tag, or a bad robot index.
            WidthError: content of another width.
        """
        self._check_addressing()
        if sender is not None and sender < 0:
            raise ConfigError(f"sender {sender} is outside 0..{self.robots}")
        head = (
            "*" * self.primary_bits + "11" if sender is None else self.primary(sender) + ("00" if sender == 0 else "11")
        )
        to = "*" * self.primary_bits if addressee is None else self.primary(addressee)
        if content is None:
            return head + to + "*" * self.content_bits
        if len(content) != self.content_bits:
            raise WidthError(f"content {content!r} has {len(content)} bits, expected {self.content_bits}")
        return head + to + content

    def to_json(self) -> dict[str, object]:
        """The layout as printed by ``mrcps tags --json``."""
        return {
            "robots": self.robots,
            "primary_bits": self.primary_bits,
            "secondary_bits": self.secondary_bits,
            "payload_bits": self.payload,
            "width": self.width,
            "segments": [s.to_json() for s in self.segments()],
        }

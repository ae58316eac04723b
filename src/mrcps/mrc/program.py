"""Robot programs written once, compiled for any robot (paper §III–IV).

A **robot-relative program** is an ordinary ``.prs`` file whose messages are a 2-bit
segment field followed by a payload, as in the paper's 5-bit Clyde program
(``00`` external, ``01`` internal, ``10`` control, ``11`` this robot's posted-global
messages). Compiled for robot ``j`` of a :class:`~mrcps.mrc.tags.TagLayout`, each
condition and action gets robot ``j``'s primary tag in front.

Conditions and actions may also name absolute segments; these stay absolute:

``@global:BITS``
    the global segment, payload ``BITS``;
``@J.posted:BITS``
    robot ``J``'s posted-global segment (``J`` an index, ``*`` any robot in a condition,
    or ``self``): "image data collected by a particular robot" that others want;
``@J>K:BITS``
    an addressed message from ``J`` to ``K`` (0 addresses every robot; sender 0 is the system
    supervisor, whose addressed messages are in the global segment); ``BITS`` is the content
    after the addressee tag.

A program narrower than the system's payload is padded, as the paper says: conditions
with ``*``, actions (and camera messages) with ``0`` bits, at the end.

Example:
    >>> from mrcps.mrc.tags import TagLayout
    >>> prog = parse_program("0011* / 10100\\n10100, ~@global:1** / 10011\\n")
    >>> [str(p) for p in prog.compile(TagLayout(3, 4), 2)]
    ['100011** / 10101000', '1010100*, ~00001*** / 10100110']
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from mrcps.errors import ConfigError, RuleSyntaxError
from mrcps.mrc.tags import SECONDARY, TagLayout
from mrcps.production import Condition, Production, ProductionSet
from mrcps.rulefile import RawProduction, parse_raw, read_rule_text

__all__ = ["RobotProgram", "load_program", "parse_program"]


@dataclass(frozen=True)
class RobotProgram:
    """A robot-relative program: productions over segment + payload.

    Attributes:
        productions: the raw productions, references kept as written.
        payload: the program's payload width (its message width minus the 2 segment bits).
        capacity, policy: header values, if any.
        externals: declared external patterns (relative).
        path: where it came from.
    """

    productions: tuple[RawProduction, ...]
    payload: int
    capacity: int | None = None
    policy: str | None = None
    externals: tuple[str, ...] = ()
    path: str = "<string>"

    @property
    def labels(self) -> list[str]:
        """Labels, unlabelled productions numbered ``p<position>``."""
        return [raw.label or f"p{i}" for i, raw in enumerate(self.productions, 1)]

    def combine(self, *others: RobotProgram) -> RobotProgram:
        """One program made of this one's productions followed by the others' (same payload width).

        Raises:
            ConfigError: different payload widths or a label used twice.
        """
        prods = list(self.productions)
        labels = set(self.labels)
        for other in others:
            if other.payload != self.payload:
                raise ConfigError(
                    f"{other.path}: payload of {other.payload} bits differs from {self.path}'s {self.payload}"
                )
            for raw, label in zip(other.productions, other.labels, strict=True):
                if label in labels:
                    raise ConfigError(f"{other.path}:{raw.line}: label {label!r} is also used in {self.path}")
                labels.add(label)
                prods.append(dataclasses.replace(raw, label=label))
        return RobotProgram(
            tuple(prods),
            self.payload,
            self.capacity,
            self.policy,
            self.externals,
            "+".join([self.path, *(o.path for o in others)]),
        )

    def relative_set(self) -> ProductionSet | None:
        """The program as a plain production set of width ``2 + payload``, if it uses no references."""
        if any(t.lstrip("~").startswith("@") for raw in self.productions for t in (*raw.conditions, raw.action)):
            return None
        prods = [
            Production(
                tuple(Condition.parse(c) for c in raw.conditions),
                raw.action,
                label,
                raw.priority,
                raw.strength,
                raw.source,
                raw.protected,
            )
            for raw, label in zip(self.productions, self.labels, strict=True)
        ]
        return ProductionSet(tuple(prods), self.payload + 2, self.capacity, self.policy, self.externals)

    def compile(self, layout: TagLayout, robot: int, *, prefix: str = "") -> ProductionSet:
        """Absolute, tagged productions for robot ``robot`` of ``layout``.

        Args:
            layout: the system's tag layout.
            robot: the robot index (1..r).
            prefix: put in front of every label (for example ``"robot2."``).

        Raises:
            ConfigError: the program's payload is wider than the system's, a reference names a robot
                outside 1..r, or addressed content does not fit; the message names file and line.
        """
        if not 1 <= robot <= layout.robots:
            raise ConfigError(f"robot index {robot} is outside 1..{layout.robots}")
        if self.payload > layout.payload:
            raise ConfigError(
                f"{self.path}: program payload of {self.payload} bits is wider than the system's {layout.payload}"
            )
        prods = []
        for raw, label in zip(self.productions, self.labels, strict=True):
            try:
                conds = tuple(
                    Condition(self._absolute(c.lstrip("~"), layout, robot, "*"), c.startswith("~"))
                    for c in raw.conditions
                )
                action = self._absolute(raw.action, layout, robot, "0")
            except ConfigError as exc:
                raise ConfigError(f"{self.path}:{raw.line}: {exc}") from None
            prods.append(
                Production(conds, action, prefix + label, raw.priority, raw.strength, raw.source, raw.protected)
            )
        return ProductionSet(
            tuple(prods),
            layout.width,
            self.capacity,
            self.policy,
            tuple(self._absolute(e, layout, robot, "*") for e in self.externals),
        )

    def _absolute(self, token: str, layout: TagLayout, robot: int, pad: str) -> str:
        k = layout.payload
        if not token.startswith("@"):
            seg, payload = token[:2], token[2:]
            return layout.primary(robot) + seg + payload + pad * (k - len(payload))
        head, bits = token[1:].split(":", 1)
        owner = head[: -len(".posted")] if head.endswith(".posted") else head.split(">")[0]
        if pad == "0" and head != "global" and owner not in ("self", str(robot)):
            raise ConfigError(
                f"robot {robot} cannot post {token!r}: a robot posts only in its own segments and the global one"
            )
        if head == "global":
            return "0" * layout.tag_bits + bits + pad * (k - len(bits))
        if head.endswith(".posted"):
            return (
                self._robot_tag(head[: -len(".posted")], layout, robot)
                + SECONDARY["posted-global"]
                + bits
                + pad * (k - len(bits))
            )
        sender, addressee = head.split(">")
        content = layout.content_bits
        if sender == "0":  # the system supervisor: addressed messages in the global segment
            if content < 0:
                raise ConfigError(f"addressed messages need a payload of at least {layout.primary_bits} bits")
            if len(bits) > content:
                raise ConfigError(f"addressed content {bits!r} has {len(bits)} bits; the system leaves {content}")
            to = self._robot_tag(addressee, layout, robot, allow_zero=True)
            return "0" * layout.tag_bits + to + bits + pad * (content - len(bits))
        if content < 0:
            raise ConfigError(f"addressed messages need a payload of at least {layout.primary_bits} bits")
        if len(bits) > content:
            raise ConfigError(f"addressed content {bits!r} has {len(bits)} bits; the system leaves {content}")
        to = self._robot_tag(addressee, layout, robot, allow_zero=True)
        return self._robot_tag(sender, layout, robot) + "11" + to + bits + pad * (content - len(bits))

    @staticmethod
    def _robot_tag(who: str, layout: TagLayout, robot: int, allow_zero: bool = False) -> str:
        if who == "*":
            return "*" * layout.primary_bits
        index = robot if who == "self" else int(who)
        if index == 0 and allow_zero:
            return "0" * layout.primary_bits
        if not 1 <= index <= layout.robots:
            raise ConfigError(f"reference to robot {index}: the system has robots 1..{layout.robots}")
        return layout.primary(index)


def parse_program(text: str, *, path: str | Path = "<string>") -> RobotProgram:
    """Parse a robot-relative program.

    Raises:
        RuleSyntaxError: malformed text, or a width below 3 (2 segment bits and a payload).
    """
    raws, parsed = parse_raw(text, path=path, refs=True)
    if parsed.width is None:
        raise RuleSyntaxError("no productions and no 'width' header: cannot tell the payload width", path=path)
    if parsed.width < 3:
        raise RuleSyntaxError(
            f"a robot-relative program needs 2 segment bits and a payload: width {parsed.width} is too narrow",
            path=path,
        )
    seen: dict[str, int] = {}
    for index, raw in enumerate(raws, 1):
        label = raw.label or f"p{index}"
        if label in seen:
            raise RuleSyntaxError(f"label {label!r} already used on line {seen[label]}", path=path, line=raw.line)
        seen[label] = raw.line
    return RobotProgram(tuple(raws), parsed.width - 2, parsed.capacity, parsed.policy, parsed.externals, str(path))


def load_program(path: str | Path) -> RobotProgram:
    """Read a robot-relative program file.

    Raises:
        RuleSyntaxError: when it cannot be read or is malformed.
    """
    return parse_program(read_rule_text(path), path=path)

"""Robot control commands and codebooks (paper §III, Table 1; §IV).

A :class:`Codebook` maps the payload of a robot's *control* messages to robot
control commands. Only messages in a robot's control segment are converted
(selected with the segment's mask). Payload codes shorter than the system's
payload are padded with 0 bits at the end, exactly as a narrower robot program's
actions are, so a program written for the 3-bit Clyde payload keeps its meaning
in a wider system.

The **default** codebook reproduces section IV (control prefix ``10``):

====== ======= =======================================
code   command paper
====== ======= =======================================
``000`` HALT    10000 Halt
``001`` LEFT    10001 Rotate vision vector ε°
``010`` TURN    10010 Rotate vision vector 180°
``011`` FAST    10011 Move fast
``100`` ALIGN   10100 Align vision vector with nearest object
====== ======= =======================================

The **full** codebook (payload of 4 bits or more) keeps those five codes (padded)
and adds the other commands of Table 1 in the free 4-bit codes: ``0001`` RIGHT,
``0011`` SCAN, ``0101`` MOVE, ``0111`` COUPLE, ``1001`` UNCOUPLE, ``1011`` GRASP,
and ``11`` followed by ``n`` in the remaining bits for EXECUTE n (n ≥ 1).

SHOW R and IMAGE R are the expert users' commands: the production system never
issues them, so no codebook may contain them.

Examples:
    >>> book = Codebook.default(payload=3)
    >>> book.command("011")
    RobotCommand(kind=<Command.FAST: 'FAST'>, n=None)
    >>> Codebook.full(payload=5).code(RobotCommand(Command.EXECUTE, 3))
    '11011'
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass

from mrcps.errors import ConfigError
from mrcps.limits import MAX_SUBROUTINES, check_limit

__all__ = ["EXPERT_COMMANDS", "Codebook", "Command", "RobotCommand"]


class Command(enum.Enum):
    """The robot control commands of Table 1, and the two expert commands."""

    SCAN = "SCAN"
    """Vision vector performs a 360° scan (only when halted)."""
    ALIGN = "ALIGN"
    """Align the vision vector with the nearest object in the vision cone."""
    TURN = "TURN"
    """Rotate the vision vector 180°."""
    LEFT = "LEFT"
    """Move the vision vector left ε°."""
    RIGHT = "RIGHT"
    """Move the vision vector right ε°."""
    MOVE = "MOVE"
    """Move in the direction of the motion vector (until HALT)."""
    FAST = "FAST"
    """Move quickly in the motion vector's direction (until HALT)."""
    HALT = "HALT"
    """Stop moving."""
    COUPLE = "COUPLE"
    """Couple the motion vector with the vision vector."""
    UNCOUPLE = "UNCOUPLE"
    """Uncouple the motion vector from the vision vector (only when halted)."""
    GRASP = "GRASP"
    """Grasp the object aligned in the vision vector (if within reach)."""
    EXECUTE = "EXECUTE"
    """Execute robot arm subroutine n, for n ≤ N."""
    SHOW = "SHOW"
    """Expert: show the part of the world in robot R's vision vector."""
    IMAGE = "IMAGE"
    """Expert: show the image messages robot R posted this step."""


EXPERT_COMMANDS = frozenset({Command.SHOW, Command.IMAGE})


@dataclass(frozen=True)
class RobotCommand:
    """A command with its argument: ``n`` for EXECUTE, the robot R for SHOW and IMAGE."""

    kind: Command
    n: int | None = None

    def __post_init__(self) -> None:
        needs_n = self.kind in (Command.EXECUTE, Command.SHOW, Command.IMAGE)
        if needs_n and (self.n is None or self.n < 1):
            raise ConfigError(f"{self.kind.value} needs an argument >= 1")
        if not needs_n and self.n is not None:
            raise ConfigError(f"{self.kind.value} takes no argument")

    @classmethod
    def parse(cls, text: str) -> RobotCommand:
        """``"HALT"``, ``"EXECUTE 3"``, ``"E3"``-style names are accepted (case-insensitive).

        Raises:
            ConfigError: an unknown command.
        """
        parts = text.strip().upper().split()
        if len(parts) == 1 and parts[0][:1] == "E" and parts[0][1:].isdigit():
            parts = ["EXECUTE", parts[0][1:]]
        try:
            kind = Command(parts[0]) if parts else None
        except ValueError:
            kind = None
        if kind is None:
            names = ", ".join(c.value for c in Command)
            raise ConfigError(f"unknown robot control command {text!r}: expected one of {names}")
        if len(parts) > 2 or (len(parts) == 2 and not parts[1].isdigit()):
            raise ConfigError(f"malformed command {text!r}")
        return cls(kind, int(parts[1]) if len(parts) == 2 else None)

    def __str__(self) -> str:
        return self.kind.value if self.n is None else f"{self.kind.value} {self.n}"


_DEFAULT = {"000": "HALT", "001": "LEFT", "010": "TURN", "011": "FAST", "100": "ALIGN"}
_FULL_EXTRA = {"0001": "RIGHT", "0011": "SCAN", "0101": "MOVE", "0111": "COUPLE", "1001": "UNCOUPLE", "1011": "GRASP"}


class Codebook:
    """Control payload codes → robot control commands, for one payload width.

    Args:
        entries: code (bit string, at most ``payload`` bits, padded with 0s) → command.
        payload: the system's payload width.

    Raises:
        ConfigError: a code too wide or not over {0,1}, two codes for one padded payload,
            or an expert command.
    """

    def __init__(self, entries: Mapping[str, RobotCommand | str], payload: int) -> None:
        self.payload = check_limit("width", payload, key="payload")
        self._by_code: dict[str, RobotCommand] = {}
        for code, cmd in entries.items():
            command = RobotCommand.parse(cmd) if isinstance(cmd, str) else cmd
            if command.kind in EXPERT_COMMANDS:
                raise ConfigError(f"{command.kind.value} is an expert command: the production system never issues it")
            if not code or set(code) - {"0", "1"} or len(code) > payload:
                raise ConfigError(f"codebook code {code!r} must be 1..{payload} bits over {{0,1}}")
            padded = code.ljust(payload, "0")
            if padded in self._by_code:
                raise ConfigError(f"codebook codes collide on payload {padded}")
            self._by_code[padded] = command

    @classmethod
    def default(cls, payload: int = 3) -> Codebook:
        """Section IV's five commands (HALT, LEFT, TURN, FAST, ALIGN)."""
        if payload < 3:
            raise ConfigError(f"the default codebook needs a payload of at least 3 bits, got {payload}")
        return cls(_DEFAULT, payload)

    @classmethod
    def full(cls, payload: int = 4) -> Codebook:
        """All twelve commands of Table 1; EXECUTE n for 1 ≤ n < 2^(payload-2), n ≤ ``MAX_SUBROUTINES``.

        No robot has more than :data:`~mrcps.limits.MAX_SUBROUTINES` subroutines, so codes for a
        larger ``n`` are left unassigned (a robot would refuse them anyway): the book holds at most
        ``10 + MAX_SUBROUTINES`` entries whatever the payload.

        Examples:
            >>> len(Codebook.full(payload=40)) - len(Codebook.full(payload=4))
            1021
        """
        if payload < 4:
            raise ConfigError(f"the full codebook needs a payload of at least 4 bits, got {payload}")
        check_limit("width", payload, key="payload")
        entries: dict[str, RobotCommand | str] = {c.ljust(4, "0"): v for c, v in _DEFAULT.items()}
        entries.update(_FULL_EXTRA)
        for n in range(1, min(1 << (payload - 2), MAX_SUBROUTINES + 1)):
            entries["11" + format(n, f"0{payload - 2}b")] = RobotCommand(Command.EXECUTE, n)
        return cls(entries, payload)

    @classmethod
    def named(cls, name: str, payload: int) -> Codebook:
        """``default`` or ``full``.

        Raises:
            ConfigError: another name.
        """
        if name == "default":
            return cls.default(payload)
        if name == "full":
            return cls.full(payload)
        raise ConfigError(f"unknown codebook {name!r}: expected 'default', 'full' or a table of code = command")

    def command(self, payload: str) -> RobotCommand | None:
        """The command a control payload encodes, or ``None`` for an unassigned code."""
        return self._by_code.get(payload)

    def code(self, command: RobotCommand) -> str:
        """The payload that encodes ``command``.

        Raises:
            ConfigError: the command is not in the codebook.
        """
        for code, cmd in self._by_code.items():
            if cmd == command:
                return code
        raise ConfigError(f"command {command} is not in this codebook")

    def items(self) -> list[tuple[str, RobotCommand]]:
        """(padded code, command) pairs, by code."""
        return sorted(self._by_code.items())

    def __len__(self) -> int:
        return len(self._by_code)

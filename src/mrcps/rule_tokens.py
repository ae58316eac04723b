"""What the rule-file parser reads a line into: :class:`RawProduction` (a production before
validation) and, for extended grammars, :class:`Token`, :class:`TokenError` and the
:data:`TokenHook` that reads them; re-exported by :mod:`mrcps.rulefile`."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from mrcps.errors import MrcpsError

__all__ = ["RawProduction", "Token", "TokenError", "TokenHook"]


class TokenError(MrcpsError, ValueError):
    """Raised by a :data:`TokenHook`: ``reason``, at ``pos`` (0-based) of the line; the parser
    turns it into a :class:`~mrcps.errors.RuleSyntaxError` naming path, line and column."""

    def __init__(self, reason: str, pos: int) -> None:
        super().__init__(reason)
        self.reason, self.pos = reason, pos


@dataclass(frozen=True)
class Token:
    """A condition or action read by a :data:`TokenHook`.

    Attributes:
        text: the token as :class:`RawProduction` keeps it.
        end: where it ends in the line.
        width: the message width it implies when it is the first token to tell (else ``None``).
    """

    text: str
    end: int
    width: int | None = None


#: ``hook(line, pos, one_message, width) -> Token | None`` reads a condition or action of an
#: extended grammar at ``pos`` (``one_message``: an action, no ``*``; ``width``: the width known so
#: far, or ``None``). It returns ``None`` when the text there is an ordinary ternary string, and
#: raises :class:`TokenError` when it is a malformed token of its own.
TokenHook = Callable[[str, int, bool, int | None], Token | None]


@dataclass(frozen=True)
class RawProduction:
    """A parsed production before validation; its action may hold ``*`` (pass-through).

    Attributes:
        conditions: condition texts, ``~`` kept.
        action: action text, ``_`` removed.
        label: explicit label or ``""``.
        priority: parsed ``priority=``.
        strength: parsed ``strength=``.
        line: the line it came from.
    """

    conditions: tuple[str, ...]
    action: str
    label: str
    priority: int
    strength: float
    line: int
    source: str = ""
    protected: bool = False
    #: the conditions and the action as written (``_`` separators kept), for :func:`~mrcps.rule_format.format_text`
    written: tuple[str, ...] = field(default=(), compare=False, repr=False)

"""Rule files (``.prs``): parsing and canonical printing.

Grammar, one item per line (``#`` starts a comment, blank lines are ignored)::

    width N                 optional header: message width n
    capacity M              optional header: list capacity m
    policy NAME             optional header: priority | strength | random
    external PATTERN        optional, repeatable: messages the outside world may post
    [label:] cond[, cond ...] / action [priority=P] [strength=S] [source=NAME] [protected]

A condition is a string over ``{0,1,*}``, negated with a leading ``~``; an
action is a string over ``{0,1}``; ``_`` may separate bits visually. Headers
come before the first production. Unlabelled productions are labelled ``p1``,
``p2``, … by their position. Every error is a :class:`RuleSyntaxError` naming
path, line and column.

Examples:
    >>> ps = parse_rules("avoid: 00011 / 10000\\n10000 / 10001\\n")
    >>> [p.label for p in ps]
    ['avoid', 'p2']
    >>> print(format_rules(ps), end="")
    width 5
    avoid: 00011 / 10000
    p2: 10000 / 10001
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from mrcps.errors import RuleSyntaxError, cut
from mrcps.limits import MAX_CAPACITY, MAX_DIGITS, MAX_PRODUCTIONS, MAX_WIDTH
from mrcps.policies import POLICIES
from mrcps.production import Condition, Production, ProductionSet
from mrcps.rule_text import read_rule_text, read_text_bounded
from mrcps.rule_tokens import RawProduction, Token, TokenError, TokenHook

__all__ = [
    "PASSTHROUGH_REASON",
    "RawProduction",
    "Token",
    "TokenError",
    "TokenHook",
    "format_production",
    "format_rules",
    "format_text",
    "load_rules",
    "parse_raw",
    "parse_rules",
    "parse_rules_with_lines",
    "read_rule_text",
    "read_text_bounded",
    "unique_labels",
]

EMPTY_REASON = "no productions: a production set has one or more (paper, section II: production_set ::= <production>+)"

PASSTHROUGH_REASON = (
    "'*' (pass-through) is not allowed in an action: when two messages match the condition the "
    "pass-through would post two actions, breaking the single-action rule (paper, section II); "
    "expand it into 2^k productions with mrcps.expand_passthrough() or `mrcps expand FILE`"
)

_HEADER = re.compile(r"(width|capacity|policy|external)(?=\s|$)(?!\s*:)\s*(\S+)?\s*(\S.*)?$")
_LABEL = re.compile(r"([A-Za-z_][A-Za-z0-9_.\-]*)\s*:")
_TERNARY = re.compile(r"[01*_]+")
_ATTR = re.compile(r"([A-Za-z_]+)(?:=(\S*))?")
_INTEGER = re.compile(rf"[+-]?[0-9]{{1,{MAX_DIGITS}}}")
_NATURAL = re.compile(r"[0-9]+")
_SOURCE = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]*")
_SPACE = re.compile(r"[ \t]*")
#: the common production line (no attributes, no '_', no extended tokens), read by one match
_SIMPLE = re.compile(
    r"[ \t]*(?:([A-Za-z_][A-Za-z0-9_.\-]*)[ \t]*:)?[ \t]*(~?[01*]+(?:[ \t]*,[ \t]*~?[01*]+)*)[ \t]*/[ \t]*([01]+)[ \t]*"
)
_COMMA = re.compile(r"[ \t]*,[ \t]*")
#: control characters other than tab (and the CR of a CRLF line end, removed before this is applied)
_BAD_CHAR = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f\x7f]|\r(?!$)")


@dataclass
class _Parsed:
    width: int | None = None
    capacity: int | None = None
    policy: str | None = None
    externals: tuple[str, ...] = ()


class _Line:
    """A cursor over one line that raises errors with the right column."""

    def __init__(self, text: str, line: int, path: str) -> None:
        self.text, self.line, self.path, self.pos = text, line, path, 0

    def error(self, reason: str, pos: int | None = None) -> RuleSyntaxError:
        return RuleSyntaxError(reason, path=self.path, line=self.line, column=(self.pos if pos is None else pos) + 1)

    def skip_space(self) -> None:
        self.pos = _SPACE.match(self.text, self.pos).end()  # type: ignore[union-attr]

    def match(self, pattern: re.Pattern[str]) -> re.Match[str] | None:
        self.skip_space()
        m = pattern.match(self.text, self.pos)
        if m:
            self.pos = m.end()
        return m

    def peek(self) -> str:
        self.skip_space()
        return self.text[self.pos : self.pos + 1]

    def ternary(self, what: str) -> tuple[str, int]:
        self.skip_space()
        start = self.pos
        m = _TERNARY.match(self.text, self.pos)
        if not m:
            found = self.text[self.pos : self.pos + 1]
            raise self.error(
                f"expected {what} over {{0,1,*}}, found {found!r}"
                if found
                else f"expected {what} over {{0,1,*}}, found end of line"
            )
        self.pos = m.end()
        bits = m.group().replace("_", "")
        if not bits:
            raise self.error(f"expected {what}, found only '_' separators", start)
        return bits, start


def _token(cur: _Line, parsed: _Parsed, what: str, hook: TokenHook | None, passthrough: bool = True) -> tuple[str, int]:
    """A condition or action: a ternary string, or a token of the ``hook``'s extended grammar.

    ``passthrough=False`` refuses ``*`` (an action).
    """
    if hook is not None:
        cur.skip_space()
        start = cur.pos
        try:
            token = hook(cur.text, start, not passthrough, parsed.width)
        except TokenError as exc:
            raise cur.error(exc.reason, exc.pos) from None
        if token is not None:
            cur.pos = token.end
            if token.width is not None and parsed.width is None:
                _set_width(cur, parsed, token.width, start)
            return token.text, start
    bits, start = cur.ternary(what)
    if not passthrough and "*" in bits:
        raise cur.error(PASSTHROUGH_REASON, cur.text.index("*", start))
    _check_width(cur, parsed, bits, start, what.split()[-1])
    return bits, start


def _parse_production(
    cur: _Line, parsed: _Parsed, allow_passthrough: bool, hook: TokenHook | None = None
) -> RawProduction:
    label = ""
    m = cur.match(_LABEL)
    if m:
        label = m.group(1)
    conditions: list[str] = []
    written: list[str] = []
    while True:
        negated = cur.peek() == "~"
        if negated:
            cur.pos += 1
        bits, start = _token(cur, parsed, "a condition", hook)
        conditions.append(("~" if negated else "") + bits)
        written.append(("~" if negated else "") + cur.text[start : cur.pos])
        sep = cur.peek()
        if sep == ",":
            cur.pos += 1
            continue
        if sep == "/":
            cur.pos += 1
            break
        raise cur.error(f"expected ',' or '/' after a condition, found {cut(sep) if sep else 'end of line'}")
    action, start = _token(cur, parsed, "an action", hook, passthrough=allow_passthrough)
    written.append(cur.text[start : cur.pos])
    priority, strength, source, protected = 0, 1.0, "", False
    seen: set[str] = set()
    while cur.peek():
        attr_start = cur.pos
        m = cur.match(_ATTR)
        if not m:
            raise cur.error(f"expected 'priority=P' or 'strength=S' after the action, found {cut(cur.text[cur.pos :])}")
        key, value = m.groups()
        if key in seen:
            raise cur.error(f"{key} given twice", attr_start)
        seen.add(key)
        value_col = m.start(2)
        if key in ("priority", "strength", "source") and not value:
            raise cur.error(f"{key} needs a value: write {key}={_EXAMPLE[key]}", attr_start)
        if key == "priority":
            if not _INTEGER.fullmatch(value or ""):
                raise cur.error(
                    f"priority must be an integer of at most {MAX_DIGITS} digits, found {cut(value)}", value_col
                )
            priority = int(value or "0")
        elif key == "strength":
            try:
                strength = float(value or "") if len(value or "") <= 64 else math.nan
            except ValueError:
                raise cur.error(f"strength must be a number, found {cut(value)}", value_col) from None
            if not (math.isfinite(strength) and strength >= 0):
                raise cur.error(f"strength must be a finite number >= 0, found {cut(value)}", value_col)
        elif key == "source":
            if not _SOURCE.fullmatch(value or ""):
                raise cur.error(f"source must be a name such as 'expert', found {cut(value)}", value_col)
            source = value or ""
        elif key == "protected":
            if value is not None:
                raise cur.error("'protected' takes no value", attr_start)
            protected = True
        else:
            raise cur.error(
                f"unknown attribute {cut(key)}: expected priority=, strength=, source= or protected", attr_start
            )
    return RawProduction(
        tuple(conditions), action, label, priority, strength, cur.line, source, protected, tuple(written)
    )


_EXAMPLE = {"priority": "1", "strength": "0.5", "source": "expert"}


def _set_width(cur: _Line, parsed: _Parsed, width: int, start: int) -> None:
    if width > MAX_WIDTH:
        raise cur.error(f"width {width:,} is past the limit of {MAX_WIDTH:,} bits (mrcps.limits.MAX_WIDTH)", start)
    parsed.width = width


def _check_width(cur: _Line, parsed: _Parsed, bits: str, start: int, what: str) -> None:
    if parsed.width is None:
        _set_width(cur, parsed, len(bits), start)
    elif len(bits) != parsed.width:
        raise cur.error(f"{what} {cut(bits)} has {len(bits)} bits, expected {parsed.width}", start)


def _parse_header(cur: _Line, parsed: _Parsed, m: re.Match[str], have_productions: bool) -> None:
    key, value = m.group(1), m.group(2)
    if m.group(3):
        raise cur.error(f"header '{key}' takes one value, found extra text {cut(m.group(3))}", m.start(3))
    if have_productions:
        raise cur.error(f"header '{key}' must come before the first production", 0)
    if value is None:
        raise cur.error(f"header '{key}' needs a value", m.end(1))
    col = m.start(2)
    if key in ("width", "capacity"):
        maximum = MAX_WIDTH if key == "width" else MAX_CAPACITY
        number = int(value) if _NATURAL.fullmatch(value) and len(value) <= MAX_DIGITS else maximum + 1
        if not _NATURAL.fullmatch(value) or number < 1:
            raise cur.error(f"{key} must be a positive integer, found {cut(value)}", col)
        if number > maximum:
            shown = f"{number:,}" if len(value) <= MAX_DIGITS else f"of {len(value):,} digits"
            raise cur.error(f"{key} {shown} is past the limit of {maximum:,} (mrcps.limits.MAX_{key.upper()})", col)
        if getattr(parsed, key) is not None and key == "capacity":
            raise cur.error("capacity given twice", 0)
        if key == "width":
            if parsed.width is not None:
                raise cur.error("width given twice (or after an external pattern)", 0)
            parsed.width = number
        else:
            parsed.capacity = number
    elif key == "policy":
        if value not in POLICIES:
            raise cur.error(f"policy must be one of {', '.join(POLICIES)}, found {cut(value)}", col)
        parsed.policy = value
    else:
        cur.pos = col
        bits, start = cur.ternary("an external pattern")
        _check_width(cur, parsed, bits, start, "external pattern")
        parsed.externals += (bits,)


def parse_raw(
    text: str, *, path: str | Path = "<string>", allow_passthrough: bool = False, token: TokenHook | None = None
) -> tuple[list[RawProduction], _Parsed]:
    """Parse rule text into raw productions and header values, without building a set.

    Args:
        text: the rule text.
        path: named in errors.
        allow_passthrough: let actions hold ``*`` (for :func:`mrcps.expand_passthrough`).
        token: a hook for an extended grammar of conditions and actions, tried before the
            ternary strings (see :data:`TokenHook`); what it returns is kept as written.

    Raises:
        RuleSyntaxError: on the first malformed line.
    """
    parsed = _Parsed()
    raws: list[RawProduction] = []
    if text.startswith("\ufeff"):  # a UTF-8 byte-order mark, as some editors write
        text = text[1:]
    check_chars = _BAD_CHAR.search(text.replace("\r\n", "\n")) is not None
    simple_ok = token is None
    for lineno, full in enumerate(text.split("\n"), 1):
        line = full.split("#", 1)[0]
        if line.endswith("\r"):  # CRLF line ends
            line = line[:-1]
        if simple_ok and len(raws) < MAX_PRODUCTIONS:
            simple = _SIMPLE.fullmatch(line)
            if simple is not None:
                label, conds, action = simple.groups()
                conditions = tuple(_COMMA.split(conds)) if "," in conds else (conds,)
                width = parsed.width if parsed.width is not None else len(action)
                if (
                    width <= MAX_WIDTH
                    and len(action) == width
                    and all(len(c) == width or len(c) == width + 1 == len(c.lstrip("~")) + 1 for c in conditions)
                    and not (check_chars and _BAD_CHAR.search(full))
                ):
                    parsed.width = width
                    written = (*conditions, action)
                    raws.append(RawProduction(conditions, action, label or "", 0, 1.0, lineno, written=written))
                    continue
        bad = _BAD_CHAR.search(full) if check_chars else None
        if bad:
            raise RuleSyntaxError(
                f"unexpected control character {bad.group()!r}: a rule file is text",
                path=path,
                line=lineno,
                column=bad.start() + 1,
            )
        if not line.strip():
            continue
        cur = _Line(line, lineno, str(path))
        m = cur.match(_HEADER)
        if m:
            _parse_header(cur, parsed, m, bool(raws))
            continue
        cur.pos = 0
        if len(raws) >= MAX_PRODUCTIONS:
            raise cur.error(f"more than {MAX_PRODUCTIONS:,} productions (mrcps.limits.MAX_PRODUCTIONS)", 0)
        raws.append(_parse_production(cur, parsed, allow_passthrough, token))  # the slow path tells what is wrong
    return raws, parsed


def parse_rules(text: str, *, path: str | Path = "<string>") -> ProductionSet:
    """Parse rule text into a :class:`ProductionSet`.

    Raises:
        RuleSyntaxError: when the text is malformed, including duplicate labels and a set without
            productions.
    """
    return parse_rules_with_lines(text, path=path)[0]


def parse_rules_with_lines(text: str, *, path: str | Path = "<string>") -> tuple[ProductionSet, dict[str, int]]:
    """:func:`parse_rules`, with the line each production starts on, by label (where a check
    reports a finding).

    Raises:
        RuleSyntaxError: as :func:`parse_rules`.

    Examples:
        >>> parse_rules_with_lines("a: 0 / 1\\n\\n1 / 0\\n")[1]
        {'a': 1, 'p2': 3}
    """
    raws, parsed = parse_raw(text, path=path)
    if not raws or parsed.width is None:
        raise RuleSyntaxError(EMPTY_REASON, path=path)
    productions = []
    lines = unique_labels(raws, path=path)
    parsed_conditions: dict[str, Condition] = {}
    for raw, label in zip(raws, lines, strict=True):
        conds = tuple(
            parsed_conditions.get(c) or parsed_conditions.setdefault(c, Condition.parse(c)) for c in raw.conditions
        )
        productions.append(Production(conds, raw.action, label, raw.priority, raw.strength, raw.source, raw.protected))
    return ProductionSet(tuple(productions), parsed.width, parsed.capacity, parsed.policy, parsed.externals), lines


def unique_labels(raws: Sequence[RawProduction], *, path: str | Path = "<string>") -> dict[str, int]:
    """Each production's label (its own, else ``p<position>``) and its line, in file order, checked
    unique: the one check of plain rule files and robot-relative programs.

    Raises:
        RuleSyntaxError: a label given twice, at its second production's line.

    Examples:
        >>> raws, _ = parse_raw("a: 0 / 1\\n1 / 0\\n")
        >>> unique_labels(raws)
        {'a': 1, 'p2': 2}
    """
    seen: dict[str, int] = {}
    for index, raw in enumerate(raws, 1):
        label = raw.label or f"p{index}"
        if label in seen:
            raise RuleSyntaxError(f"label {cut(label)} already used on line {seen[label]}", path=path, line=raw.line)
        seen[label] = raw.line
    return seen


def load_rules(path: str | Path) -> ProductionSet:
    """Read and parse a ``.prs`` file.

    Raises:
        RuleSyntaxError: when the file is malformed or cannot be read.
    """
    return parse_rules(read_rule_text(path), path=path)


# the canonical printing lives in rule_format (which reads text with this module's parser): re-exported
from mrcps.rule_format import format_production, format_rules, format_text  # noqa: E402

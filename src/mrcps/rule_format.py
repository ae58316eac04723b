"""Rule files printed in canonical form: a production, a production set, and rule text with its
comments kept (``mrcps fmt``); re-exported by :mod:`mrcps.rulefile`.

Examples:
    >>> print(format_text("width 3\\n  a:001/ 010   priority=2 # go\\n"), end="")
    width 3
    a: 001 / 010 priority=2   # go
"""

from __future__ import annotations

from pathlib import Path

from mrcps.production import Production, ProductionSet
from mrcps.rule_tokens import RawProduction, TokenHook
from mrcps.rulefile import _HEADER, _LABEL, parse_raw

__all__ = ["format_production", "format_rules", "format_text"]


def format_production(p: Production) -> str:
    """One production in canonical form: ``label: c1, ~c2 / action [priority=P] [strength=S]``."""
    return f"{p.label}: {p}" + _attributes(p.priority, p.strength, p.source, p.protected)


def _attributes(priority: int, strength: float, source: str, protected: bool) -> str:
    """A production's attributes as written after its action (only those not at their default)."""
    text = ""
    if priority != 0:
        text += f" priority={priority}"
    if strength != 1.0:
        text += f" strength={strength!r}"
    if source:
        text += f" source={source}"
    if protected:
        text += " protected"
    return text


def _format_raw(raw: RawProduction, gap: int = 1) -> str:
    """One raw production in canonical spacing, its label (then ``gap`` spaces) only when written."""
    tokens = raw.written or (*raw.conditions, raw.action)
    text = (f"{raw.label}:" + " " * gap if raw.label else "") + ", ".join(tokens[:-1]) + " / " + tokens[-1]
    return text + _attributes(raw.priority, raw.strength, raw.source, raw.protected)


def format_text(
    text: str, *, path: str | Path = "<string>", token: TokenHook | None = None, allow_passthrough: bool = False
) -> str:
    """Rule text in canonical form, comments kept (``mrcps fmt``).

    Each header and production is printed in canonical spacing (``label: c1, ~c2 / action`` then
    its attributes in the order priority, strength, source, protected; a label only when written,
    the spaces after it kept so that aligned columns stay aligned; conditions and actions as
    written, ``_`` separators kept), a ``width`` header is added before the first item when the
    file has none, comments are kept
    where they are (a trailing comment at its column when the code still fits before it, else two
    spaces after it), runs of blank lines become one, and the text ends with one newline.
    Formatting is idempotent, and the result parses to the same productions.

    Raises:
        RuleSyntaxError: when the text is malformed (as :func:`parse_raw`).
    """
    raws, parsed = parse_raw(text, path=path, allow_passthrough=allow_passthrough, token=token)
    by_line = {raw.line: raw for raw in raws}
    if text.startswith("\ufeff"):
        text = text[1:]
    out: list[str] = []
    lines = text.split("\n")
    width_written = any(
        (m := _HEADER.match(full.partition("#")[0].strip())) is not None and m.group(1) == "width" for full in lines
    )
    for lineno, full in enumerate(lines, 1):
        code, hash_, comment = full.partition("#")
        comment = (hash_ + comment).rstrip()
        code = code.rstrip("\r")
        if not code.strip():
            if comment or (out and out[-1] != ""):
                out.append(comment)
            continue
        m = _HEADER.match(code.strip())
        if lineno in by_line:
            label = _LABEL.match(code, len(code) - len(code.lstrip()))
            gap = len(code[label.end() :]) - len(code[label.end() :].lstrip(" \t")) if label else 1
            line = _format_raw(by_line[lineno], max(1, gap))
        elif m:
            key, value = m.group(1), m.group(2) or ""
            line = f"{key} {int(value)}" if key in ("width", "capacity") else f"{key} {value.replace('_', '')}"
        else:  # pragma: no cover - parse_raw accepted the line as one or the other
            line = code.strip()
        if not width_written and parsed.width is not None:
            out.append(f"width {parsed.width}")
            width_written = True
        if comment:
            column = len(code.rstrip()) + (len(code) - len(code.rstrip()))
            line = line.ljust(column) + comment if len(line) < column else f"{line}  {comment}"
        out.append(line)
    while out and out[-1] == "":
        out.pop()
    return "\n".join(out) + "\n" if out else ""


def format_rules(ps: ProductionSet) -> str:
    """Print a production set in canonical form; ``parse_rules(format_rules(ps)) == ps``."""
    lines = [f"width {ps.width}"]
    if ps.capacity is not None:
        lines.append(f"capacity {ps.capacity}")
    if ps.policy is not None:
        lines.append(f"policy {ps.policy}")
    lines += [f"external {e}" for e in ps.externals]
    lines += [format_production(p) for p in ps]
    return "\n".join(lines) + "\n"

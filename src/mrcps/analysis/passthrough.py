"""Emulating action pass-through (paper §II).

A ``*`` in an action would pass the matched message's bit through; the paper
forbids it (two matching messages would post two actions) and notes that it can
be emulated by more than one production: each ``*`` in the condition under an
action ``*`` is replaced by 0 and by 1, in both places. A production with ``k``
such positions becomes ``2^k`` productions. Where the condition holds a 0 or 1
under an action ``*``, that digit is simply copied.

Examples:
    >>> [str(p) for p in expand_passthrough("01*11", "11*10")]
    ['01011 / 11010', '01111 / 11110']
"""

from __future__ import annotations

from itertools import product
from pathlib import Path

from mrcps.errors import RuleSyntaxError, cut
from mrcps.limits import MAX_PRODUCTIONS
from mrcps.production import Production, ProductionSet
from mrcps.rulefile import EMPTY_REASON, parse_raw

__all__ = ["expand_passthrough", "expand_rules"]


def expand_passthrough(
    condition: str, action: str, *, label: str = "", priority: int = 0, strength: float = 1.0
) -> list[Production]:
    """Expand one single-condition production whose action may hold ``*``.

    Args:
        condition: a pattern over {0,1,*} (not negated: nothing would be passed through).
        action: a pattern over {0,1,*} of the same width.
        label: base label; expansions are labelled ``label.BITS`` with the substituted bits.

    Raises:
        RuleSyntaxError: a negated condition or differing widths.
    """
    condition, action = condition.replace("_", ""), action.replace("_", "")
    if condition.startswith("~"):
        raise RuleSyntaxError(f"pass-through needs a plain condition; {cut(condition)} is negated")
    if len(condition) != len(action):
        raise RuleSyntaxError(f"condition {cut(condition)} and action {cut(action)} differ in width")
    action = "".join(c if a == "*" and c != "*" else a for c, a in zip(condition, action, strict=True))
    free = [i for i, (c, a) in enumerate(zip(condition, action, strict=True)) if a == "*"]
    if not free:
        return [Production.of([condition], action, label=label, priority=priority, strength=strength)]
    out = []
    for bits in product("01", repeat=len(free)):
        cond, act = list(condition), list(action)
        for i, b in zip(free, bits, strict=True):
            cond[i] = act[i] = b
        name = f"{label}.{''.join(bits)}" if label else ""
        out.append(Production.of(["".join(cond)], "".join(act), label=name, priority=priority, strength=strength))
    return out


def expand_rules(text: str, *, path: str | Path = "<string>") -> ProductionSet:
    """Parse rule text that may use pass-through and return the expanded set.

    Raises:
        RuleSyntaxError: malformed text, or pass-through in a production with several conditions.
    """
    raws, parsed = parse_raw(text, path=path, allow_passthrough=True)
    if not raws:
        raise RuleSyntaxError(EMPTY_REASON, path=path)
    prods: list[Production] = []
    total = 0
    for index, raw in enumerate(raws, 1):
        label = raw.label or f"p{index}"
        free = sum(1 for c, a in zip(raw.conditions[0].lstrip("~"), raw.action, strict=False) if a == "*" and c == "*")
        total += 1 << free if free < 64 else MAX_PRODUCTIONS + 1
        if total > MAX_PRODUCTIONS:
            raise RuleSyntaxError(
                f"the expansion passes {MAX_PRODUCTIONS:,} productions (mrcps.limits.MAX_PRODUCTIONS): "
                f"this production alone has {free} pass-through bits, 2^{free} productions",
                path=path,
                line=raw.line,
            )
        if "*" not in raw.action:
            prods.append(
                Production.of(raw.conditions, raw.action, label=label, priority=raw.priority, strength=raw.strength)
            )
            continue
        if len(raw.conditions) != 1:
            raise RuleSyntaxError(
                "pass-through can only be used with a single condition (paper, section II)", path=path, line=raw.line
            )
        try:
            prods += expand_passthrough(
                raw.conditions[0], raw.action, label=label, priority=raw.priority, strength=raw.strength
            )
        except RuleSyntaxError as exc:
            raise RuleSyntaxError(exc.reason, path=path, line=raw.line) from None
    width = parsed.width if parsed.width is not None else 1
    return ProductionSet(tuple(prods), width, parsed.capacity, parsed.policy, parsed.externals)

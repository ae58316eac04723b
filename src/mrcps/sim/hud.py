"""Internal: the heads-up display beside the arena, for :mod:`mrcps.sim.render`: the message list
decoded by segment, the robots' commands, the events, in wrapped panels.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from mrcps.sim.drawing import EVENTS, GREY, INK, Event, mono_font, robot_colour

if TYPE_CHECKING:
    from mrcps.sim.simulation import Simulation

__all__ = ["Panel", "decode_list", "draw_hud", "list_lines", "segments", "stride_text", "wrap"]

# --- the list, decoded -----------------------------------------------------------------------


def segments(decoded: Sequence[dict[str, Any]]) -> list[tuple[str, list[tuple[str, str]]]]:
    """Decoded messages (a step line's ``list``) grouped by segment: ``[(segment, [(message, meaning), …]), …]``."""
    groups: dict[str, list[tuple[str, str]]] = {}
    for d in decoded:
        groups.setdefault(d["segment"], []).append((d["message"], d["meaning"]))
    return list(groups.items())


def decode_list(sim: Simulation, messages: Sequence[str]) -> list[tuple[str, list[tuple[str, str]]]]:
    """The messages grouped by segment, each with what it says: ``[(segment, [(message, meaning), …]), …]``.

    Segments come in list order (global, then each robot's external, internal, control and
    posted-global segments). Camera messages read as the occupant and its range, control
    messages as the robot's command (through its codebook), lock messages as their type and
    quadrant, addressed messages as their addressee and content
    (:func:`mrcps.sim.tracefile.decode_message`).
    """
    from mrcps.sim.tracefile import decode_list as decoded

    return segments(decoded(sim, messages))


# --- the heads-up display --------------------------------------------------------------------

_LINE = 14
#: a wrapped line's continuation is indented this many pixels more than its first line
_HANG = 14


def wrap(text: str, chars: int) -> list[str]:
    """``text`` in lines of at most ``chars`` characters, broken after ``"; "``, ``", "`` or a space
    (a word longer than a line is broken inside), never cut short.

    Examples:
        >>> wrap("robot2.control (4): HALT; LEFT; FAST; ALIGN", 24)
        ['robot2.control (4):', 'HALT; LEFT; FAST; ALIGN']
    """
    import textwrap

    return textwrap.wrap(text, max(4, chars), break_on_hyphens=False) or [""]


class Panel:
    """Lines of text down a column: a line too long for it wraps, hanging under its start; text stops
    when the column is full."""

    def __init__(self, d: Any, x: int, y: int, width: int, bottom: int) -> None:
        self.d, self.x, self.y, self.width, self.bottom = d, x, y, width, bottom
        self.font, self.bold = mono_font(11), mono_font(12)

    def chars(self, indent: int = 0, *, bold: bool = False) -> int:
        """How many characters fit on a line at ``indent`` pixels (the font is monospaced)."""
        font = self.bold if bold else self.font
        char = float(font.getlength("m")) if hasattr(font, "getlength") else 7.0
        return max(4, int((self.width - indent) // max(1.0, char)))

    def lines(self, text: str, indent: int = 0, *, bold: bool = False) -> list[tuple[str, int]]:
        """``text`` wrapped to the column: ``(line, indent)`` pairs, the continuations hanging."""
        first, *rest = wrap(text, self.chars(indent, bold=bold))
        if rest:  # the rest hangs under the start: wrap it again to the narrower lines
            rest = wrap(" ".join(rest), self.chars(indent + _HANG, bold=bold))
        return [(first, indent)] + [(part, indent + _HANG) for part in rest]

    def room(self, lines: int = 1) -> bool:
        return self.y + lines * _LINE <= self.bottom

    def line(self, text: str, fill: tuple[int, int, int] = INK, indent: int = 0, *, bold: bool = False) -> bool:
        """Draw ``text`` (wrapped); ``False`` when the column had no room for all of it."""
        for part, at in self.lines(text, indent, bold=bold):
            if not self.room():
                return False
            self.d.text((self.x + at, self.y), part, fill=fill, font=self.bold if bold else self.font)
            self.y += _LINE
        return True

    def rule(self) -> None:
        if self.room(2):
            self.d.line([(self.x, self.y + 4), (self.x + self.width, self.y + 4)], fill=(200, 200, 200))
            self.y += 9


def stride_text(every: int) -> str:
    """What a GIF's frames are: ``"a frame every step"`` or ``"a frame every 5 steps"``."""
    return "a frame every step" if every <= 1 else f"a frame every {every} steps"


def draw_hud(
    d: Any,
    head: dict[str, Any],
    line: dict[str, Any],
    p: Panel,
    events: Sequence[Event],
    total: int | None,
    every: int = 1,
) -> None:
    """The heads-up display of one step line in panel ``p``: the run, each robot's commands, the list, the events.

    ``total`` is the run's length in steps (``None`` when unknown), ``every`` the GIF's stride.
    """
    metrics = line["metrics"]
    p.line(f"{head['scenario']} · seed {head['seed']}", bold=True)
    of = f" / {total}" if total is not None else ""
    p.line(f"step {line['step']}{of} · {stride_text(every)}", bold=True)
    p.line(f"rats caught {metrics['rats_caught'] + metrics['rats_grasped']} · Clyde contacts "
           f"{metrics['elephant_contacts']}", GREY)  # fmt: skip
    p.rule()
    robots, world = line["robots"], line["world"]["robots"]
    for r in world[:8]:
        j = r["robot"]
        p.line(f"robot {j} {robots[str(j)]['name']} · {r['motion']} · heading {r['heading']:.0f}°", robot_colour(j))
        p.line("commands: " + (", ".join(robots[str(j)]["commands"]) or "—"), INK, 14)
    if len(world) > 8:
        p.line(f"(+{len(world) - 8} more robots)", GREY)
    p.rule()
    p.line(f"message list ({len(line['messages'])})", bold=True)
    budget = (p.bottom - p.y - 4 * _LINE - 9) // _LINE  # leave room for the events
    for text, colour, indent in list_lines(line["list"], budget, compact=len(world) > 1, panel=p):
        p.line(text, colour, indent)
    p.rule()
    p.line("events", bold=True)
    for e in events[-3:][::-1]:
        p.line(f"step {e.step}: {e.name} (robot {e.robot})", EVENTS[e.kind][1], 14)
    if not events:
        p.line("none yet", GREY, 14)


def list_lines(
    decoded: Sequence[dict[str, Any]], budget: int, *, compact: bool, panel: Panel | None = None
) -> list[tuple[str, tuple[int, int, int], int]]:
    """The decoded list (a step line's ``list``) as at most ``budget`` lines: a heading per segment and its messages
    (or, ``compact``, one entry per segment), ending with how many messages did not fit.

    With a ``panel``, an entry too long for it is wrapped onto lines of its own (each counted in the
    budget), so no message is cut short: a segment that does not fit whole is left out and counted.
    """
    if not decoded:
        return [("(empty: nothing fires)", GREY, 14)]
    lines: list[tuple[str, tuple[int, int, int], int]] = []
    shown = 0
    for segment, rows in segments(decoded):
        if compact:
            block = [(f"{segment} ({len(rows)}): " + "; ".join(m for _, m in rows), INK, 0)]
        else:
            keep = rows if len(rows) <= 4 else rows[:3]
            block = [(segment, GREY, 0)] + [(f"{bits}  {meaning}", INK, 14) for bits, meaning in keep]
            if len(keep) < len(rows):
                block.append((f"+{len(rows) - len(keep)} more", GREY, 14))
        if panel is not None:
            block = [(part, colour, at) for text, colour, indent in block for part, at in panel.lines(text, indent)]
        last = shown + len(rows) == len(decoded)
        room = budget - len(lines) - (0 if last else 1)  # keep a line to say what did not fit
        if len(block) > room:
            room = budget - len(lines) - 1
            if room >= 2 and not compact and panel is None:  # the segment's first messages
                lines += block[:room]
                shown += room - 1
            break
        lines += block
        shown += len(rows)
    if shown < len(decoded):
        lines.append((f"… {len(decoded) - shown} more messages", GREY, 0))
    return lines

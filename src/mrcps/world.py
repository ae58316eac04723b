"""The outside world (paper §II, last paragraph): it posts messages and reads the list.

An :class:`OutsideWorld` is asked, before each list is built, for the messages
it posts into list ``t`` (``post``), is shown every finished step (``read``),
and says whether it may still post into some list after ``t`` (``has_more``).
While it may, an empty list is only a quiet step and no cycle is claimed.

:class:`Feed` replays a JSON-lines file of ``{"step": t, "messages": [...]}``. Loaded
for a width, it checks and encodes each distinct posting once, so every step hands the
engine ready ``uint64`` rows (a repeating feed replays the same arrays).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from mrcps.errors import FeedError, RuleSyntaxError, cut
from mrcps.limits import MAX_STEP, check_limit
from mrcps.message_list import Rows, bits_to_rows, first_bad_bits, words_for
from mrcps.rulefile import read_text_bounded
from mrcps.trace import StepRecord

__all__ = ["Feed", "OutsideWorld", "Silence"]

Posting = Sequence[str] | Sequence[int] | Rows


@runtime_checkable
class OutsideWorld(Protocol):
    """What a production system talks to."""

    def post(self, step: int) -> Posting:
        """Messages to post into list ``step`` (bit strings, ints, or encoded ``uint64`` rows)."""
        ...

    def read(self, record: StepRecord) -> None:
        """See the finished list of ``record.step``."""
        ...

    def has_more(self, step: int) -> bool:
        """Whether the world may post into any list after ``step``."""
        ...


class Silence:
    """A world that never posts."""

    def post(self, step: int) -> Posting:
        """Nothing."""
        return ()

    def read(self, record: StepRecord) -> None:
        """Ignore the list."""

    def has_more(self, step: int) -> bool:
        """Never."""
        return False


class Feed:
    """External messages per step, optionally replayed from the start when they run out.

    Args:
        steps: messages (bit strings) by step number.
        repeat: replay with period ``last step + 1`` forever.
        width: the system's width. Given it, every message is checked and each distinct
            posting is encoded once, and ``post`` hands out read-only ``uint64`` rows;
            without it the strings are posted as given and the engine checks them each step.

    Raises:
        MessageError, WidthError: with ``width``, a message that is not a ``width``-bit string.

    Examples:
        >>> feed = Feed({0: ["01"], 2: ["10", "11"]}, width=2)
        >>> feed.post(2).tolist()
        [[2], [3]]
    """

    def __init__(self, steps: Mapping[int, Sequence[str]], *, repeat: bool = False, width: int | None = None) -> None:
        self.width = width
        given = {t: list(ms) for t, ms in steps.items() if len(ms)}
        self._steps: dict[int, Posting] = dict(given) if width is None else _encode_postings(given, width)
        self._empty: Posting = () if width is None else _frozen(np.empty((0, words_for(width)), dtype=np.uint64))
        self._last = max(self._steps, default=-1)
        self.repeat = repeat and self._last >= 0
        self.period = max(steps, default=-1) + 1 if steps else 0

    @classmethod
    def load(cls, path: str | Path, width: int, *, repeat: bool = False) -> Feed:
        """Read a feed file, check every message against ``width`` and encode it.

        Total: any file gives a feed or a :class:`FeedError` with a line (never another
        exception): unreadable, binary or non-UTF-8 files, deep nesting, huge numbers, and step
        numbers past :data:`~mrcps.limits.MAX_STEP` are refused.

        Raises:
            FeedError: naming the file, line and step of the first bad entry.
            LimitError: ``width`` past :data:`~mrcps.limits.MAX_WIDTH`.
        """
        check_limit("width", width)
        try:
            text = read_text_bounded(path, "feed")
        except RuleSyntaxError as exc:
            raise FeedError(exc.reason, path=path, line=exc.line if exc.line > 1 or exc.column > 1 else 0) from None
        if text.startswith("\ufeff"):
            text = text[1:]
        steps: dict[int, list[str]] = {}
        for lineno, line in enumerate(text.split("\n"), 1):
            if not line.strip():
                continue
            try:
                obj = json.loads(line)
            except json.JSONDecodeError as exc:
                raise FeedError(f"not JSON: {exc.msg} (column {exc.colno})", path=path, line=lineno) from None
            except RecursionError:
                raise FeedError("not JSON this reader accepts: nested too deeply", path=path, line=lineno) from None
            except ValueError as exc:  # an integer of more than 4,300 digits
                raise FeedError(
                    f"not JSON this reader accepts: {cut(str(exc), 80)[1:-1]}", path=path, line=lineno
                ) from None
            step, messages = cls._check_entry(obj, width, path, lineno)
            if step in steps:
                raise FeedError(f"step {step} given twice", path=path, line=lineno)
            steps[step] = messages
        return cls(steps, repeat=repeat, width=width)

    @staticmethod
    def _check_entry(obj: object, width: int, path: str | Path, lineno: int) -> tuple[int, list[str]]:
        if not isinstance(obj, dict) or set(obj) != {"step", "messages"}:
            raise FeedError('expected an object {"step": t, "messages": [...]}', path=path, line=lineno)
        step, messages = obj["step"], obj["messages"]
        if not isinstance(step, int) or isinstance(step, bool) or step < 0:
            shown = "a huge integer" if isinstance(step, int) and step.bit_length() > 64 else cut(repr(step))[1:-1]
            raise FeedError(f"step must be an integer >= 0, got {shown}", path=path, line=lineno)
        if step > MAX_STEP:
            raise FeedError(f"step {step:,} is past the limit of {MAX_STEP:,}", path=path, line=lineno)
        if not isinstance(messages, list) or not all(isinstance(m, str) for m in messages):
            raise FeedError(f"step {step}: messages must be a list of bit strings", path=path, line=lineno)
        bad = first_bad_bits(messages, width)
        if bad is not None:
            m = messages[bad]
            reason = (
                f"not a bit string over {{0,1}}: {cut(m)}"
                if not m or set(m) - {"0", "1"}
                else f"message {cut(m)} has {len(m)} bits, expected {width}"
            )
            raise FeedError(f"step {step}, message {bad + 1}: {reason}", path=path, line=lineno)
        return step, messages

    def post(self, step: int) -> Posting:
        """The messages of ``step`` (modulo the period when repeating)."""
        if self.repeat:
            step %= self.period
        return self._steps.get(step, self._empty)

    def read(self, record: StepRecord) -> None:
        """A feed does not look at the list."""

    def has_more(self, step: int) -> bool:
        """Whether a later step still has messages."""
        return self.repeat or step < self._last


def _frozen(rows: Rows) -> Rows:
    rows.flags.writeable = False
    return rows


def _encode_postings(steps: Mapping[int, list[str]], width: int) -> dict[int, Posting]:
    """Encode each distinct posting once; steps with equal postings share one read-only array."""
    encoded: dict[tuple[str, ...], Rows] = {}
    out: dict[int, Posting] = {}
    for t, messages in steps.items():
        key = tuple(messages)
        rows = encoded.get(key)
        if rows is None:
            rows = encoded[key] = _frozen(bits_to_rows(messages, width))
        out[t] = rows
    return out

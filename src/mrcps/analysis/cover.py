"""Covers of {0,1}^n (paper §II): does a set of conditions match every n-bit string?

A cover keeps the list from ever emptying. Deciding it is co-NP-complete in
general, so it is handed to a SAT solver (python-sat): a string ``x`` escapes
condition ``c`` when it differs from ``c`` at some fixed position, one clause
per condition; the conditions cover the space iff the clauses are unsatisfiable,
and a model is an uncovered string. python-sat is imported only when a solver is needed, so
``import mrcps`` works without it.

:func:`single_message_cover` asks the question for whole productions, negated conditions
included, over the **one-message lists** ``{x}``, ``x`` in {0,1}^n (the paper's cover is of
strings, §II): production ``p`` is satisfied by ``{x}`` iff ``x`` matches every positive
condition of ``p`` and none of its negated ones. ``x`` escapes ``p`` iff it differs from some
positive condition at a fixed position, or matches some negated condition; the latter is a
conjunction, named by one auxiliary variable ``y_d`` with ``y_d → (x agrees with d)`` per
negated condition ``d`` (Tseitin), so each production is one clause. "Covered" means every
one-message list satisfies some production; with negated conditions a longer list can still
satisfy none (a message may switch a production off), which the caller says.

Examples:
    >>> covers(["0*", "1*"], 2).covered
    True
    >>> r = covers(["00", "01", "1*"], 2); r.covered
    True
    >>> covers(["0*", "11"], 2).witness
    '10'
"""

from __future__ import annotations

import math
import re
import threading
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mrcps.errors import ConfigError, MrcpsError, WidthError, cut
from mrcps.production import Condition

__all__ = ["CoverResult", "covers", "intersect", "single_message_cover"]

_PATTERN = re.compile(r"[01*]+")


def _solver_class() -> Any:
    """python-sat's ``Solver``, imported on first use.

    Raises:
        MrcpsError: python-sat is not installed.
    """
    try:
        from pysat.solvers import Solver
    except ImportError:
        raise MrcpsError(
            "covers() needs a SAT solver: the python-sat package is not installed (pip install python-sat)"
        ) from None
    return Solver


def _clauses(patterns: list[str], n: int) -> list[list[int]] | None:
    """One clause per distinct pattern (``None`` when one is all ``*``: everything is covered).

    A string escapes a condition when it differs at a fixed position: ``x_i`` for a 0, ``-x_i``
    for a 1. Built with arrays, a few thousand patterns at a time.
    """
    if not patterns:
        return []
    index = np.arange(1, n + 1, dtype=np.int64)
    chunk = max(1, (1 << 22) // n)
    distinct = np.unique(
        np.frombuffer("".join(patterns).encode("ascii"), dtype=np.uint8).reshape(len(patterns), n), axis=0
    )
    clauses: list[list[int]] = []
    for start in range(0, len(distinct), chunk):
        block = distinct[start : start + chunk]
        fixed = block != ord("*")
        counts = fixed.sum(axis=1)
        if not counts.all():
            return None
        rows, cols = np.nonzero(fixed)
        flat = np.where(block[rows, cols] == ord("1"), -index[cols], index[cols]).tolist()
        ends = np.cumsum(counts).tolist()
        clauses += [flat[b - c : b] for b, c in zip(ends, counts.tolist(), strict=True)]
    return clauses


@dataclass(frozen=True)
class CoverResult:
    """The answer of :func:`covers`.

    Attributes:
        covered: every n-bit string matches some condition.
        witness: when not covered, an n-bit string that no condition matches.
        undecided: the solver ran out of time (``covered`` is then false and there is no witness).
    """

    covered: bool
    witness: str | None = None
    undecided: bool = False

    def __bool__(self) -> bool:
        return self.covered

    @property
    def verdict(self) -> str:
        """``"covered"``, ``"not covered"`` or ``"undecided"``."""
        return "undecided" if self.undecided else "covered" if self.covered else "not covered"


def covers(
    conditions: Iterable[str | Condition], n: int, *, solver: str | None = None, timeout: float | None = None
) -> CoverResult:
    """Decide whether the patterns cover {0,1}^n, with an uncovered witness when not.

    Args:
        conditions: patterns over {0,1,*} of width ``n`` (strings or non-negated conditions).
        n: the width.
        solver: a python-sat solver name (default ``cadical153``, or ``glucose4`` with a
            ``timeout``: CaDiCaL cannot be interrupted).
        timeout: seconds the solver may run (``None``: no bound); past them the result is
            ``undecided``.

    Raises:
        WidthError: a pattern of another width.
        ConfigError: a negated condition (a cover is made of patterns).
        MrcpsError: python-sat is not installed (and the answer needs a solver).
    """
    patterns: list[str] = []
    for c in conditions:
        if isinstance(c, Condition) and c.negated:
            raise ConfigError(f"a cover is made of plain patterns; got the negated condition {c}")
        if isinstance(c, str) and c.startswith("~"):
            raise ConfigError(f"a cover is made of plain patterns; got the negated condition {cut(c)}")
        pattern = c.pattern if isinstance(c, Condition) else c.replace("_", "")
        if len(pattern) != n:
            raise WidthError(f"pattern {cut(pattern)} has {len(pattern)} bits, expected {n}")
        if not _PATTERN.fullmatch(pattern):
            Condition.parse(pattern)  # raises the usual error (a negated or malformed pattern)
        patterns.append(pattern)
    clauses = _clauses(patterns, n)
    if clauses is None:
        return CoverResult(True)
    return _solve(clauses, n, solver, timeout)


def _solve(clauses: list[list[int]], n: int, solver: str | None, timeout: float | None) -> CoverResult:
    """Solve ``clauses`` (variables 1..n are the string's bits): unsatisfiable is covered, a model
    an uncovered string."""
    if timeout is not None and not (math.isfinite(timeout) and timeout > 0):
        raise ConfigError(f"the cover timeout must be a finite number of seconds > 0, got {timeout}")
    name = solver or ("cadical153" if timeout is None else "glucose4")
    with _solver_class()(name=name, bootstrap_with=clauses) as s:
        if timeout is None:
            answer: bool | None = s.solve()
        else:
            timer = threading.Timer(timeout, s.interrupt)
            timer.start()
            try:
                answer = s.solve_limited(expect_interrupt=True)
            finally:
                timer.cancel()
        if answer is None:
            return CoverResult(False, undecided=True)
        if not answer:
            return CoverResult(True)
        model = {abs(lit): lit > 0 for lit in s.get_model() or ()}
    return CoverResult(False, "".join("1" if model.get(i + 1, False) else "0" for i in range(n)))


def _escape_literals(c: Condition, n: int) -> list[int]:
    """Literals of "x differs from ``c`` at a fixed position" (``x_i`` for a 0, ``-x_i`` for a 1)."""
    return [(-(i + 1) if ch == "1" else i + 1) for i, ch in enumerate(c.pattern) if ch != "*"]


def single_message_cover(
    productions: Iterable[Sequence[Condition]],
    n: int,
    *,
    solver: str | None = None,
    timeout: float | None = None,
) -> CoverResult:
    """Whether every one-message list ``{x}`` satisfies some production, negated conditions
    included (see the module docstring), with a witness ``x`` on which none fires when not.

    Args:
        productions: each production's conditions (width ``n``).
        n: the width.
        solver: as :func:`covers`.
        timeout: as :func:`covers`; past it the result is ``undecided``.

    Raises:
        WidthError: a condition of another width.
        MrcpsError: python-sat is not installed (and the answer needs a solver).

    Examples:
        >>> a, b = [Condition.parse("~00")], [Condition.parse("00")]
        >>> single_message_cover([a, b], 2).covered   # a fires on 01, 10, 11; b on 00
        True
        >>> single_message_cover([a], 2).witness
        '00'
    """
    positive_only: list[str] = []
    clauses: list[list[int]] = []
    aux = n
    for conds in productions:
        for c in conds:
            if len(c.pattern) != n:
                raise WidthError(f"condition {cut(str(c))} has {len(c.pattern)} bits, expected {n}")
        if not any(c.negated for c in conds):
            single = intersect(c.pattern for c in conds)
            if single is not None:  # contradictory positives never fire: no clause
                positive_only.append(single)
            continue
        clause: set[int] = set()
        for c in conds:
            if not c.negated:
                clause.update(_escape_literals(c, n))
        if any(-lit in clause for lit in clause):
            continue  # contradictory positive conditions: it never fires, every x escapes it
        for c in conds:
            if c.negated:
                agree = [-lit for lit in _escape_literals(c, n)]
                if not agree:  # ~**…*: the message itself matches it, so it never fires
                    clause = set()
                    break
                aux += 1
                clauses += [[-aux, lit] for lit in agree]
                clause.add(aux)
        else:
            clauses.append(sorted(clause))
    plain = _clauses(positive_only, n)
    if plain is None:
        return CoverResult(True)
    every = [*plain, *clauses]
    if any(not c for c in every):  # a production satisfied by every one-message list
        return CoverResult(True)
    return _solve(every, n, solver, timeout)


def intersect(patterns: Iterable[str]) -> str | None:
    """The pattern matched exactly by messages matching all ``patterns``; ``None`` if contradictory."""
    out: list[str] | None = None
    for p in patterns:
        if out is None:
            out = list(p)
            continue
        for i, ch in enumerate(p):
            if ch == "*":
                continue
            if out[i] == "*":
                out[i] = ch
            elif out[i] != ch:
                return None
    return "".join(out) if out is not None else None

"""Covers of {0,1}^n (paper §II): does a set of conditions match every n-bit string?

A cover keeps the list from ever emptying. Deciding it is co-NP-complete in
general, so it is handed to a SAT solver (python-sat): a string ``x`` escapes
condition ``c`` when it differs from ``c`` at some fixed position, one clause
per condition; the conditions cover the space iff the clauses are unsatisfiable,
and a model is an uncovered string. python-sat is imported only when a solver is needed, so
``import mrcps`` works without it.

Example:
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
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from mrcps.errors import ConfigError, MrcpsError, WidthError, cut
from mrcps.production import Condition

__all__ = ["CoverResult", "covers"]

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
    clauses: set[tuple[int, ...]] = set()
    positive = list(range(1, n + 1))
    negative = [-i for i in positive]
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
        # a string escapes the condition when it differs at a fixed position: x_i for a 0, not x_i for a 1
        clause = tuple((negative[i] if ch == "1" else positive[i]) for i, ch in enumerate(pattern) if ch != "*")
        if not clause:
            return CoverResult(True)
        clauses.add(clause)
    if timeout is not None and not (math.isfinite(timeout) and timeout > 0):
        raise ConfigError(f"the cover timeout must be a finite number of seconds > 0, got {timeout}")
    name = solver or ("cadical153" if timeout is None else "glucose4")
    with _solver_class()(name=name, bootstrap_with=[list(c) for c in clauses]) as s:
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

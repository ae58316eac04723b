"""The findings of the static checks: a :class:`Finding` of a registered :class:`FindingKind`
(a stable ``code``, a :class:`Severity`, a one-line ``why``), and :class:`CheckReport`, what
:func:`~mrcps.analysis.check.check_productions` found.

Adding a kind is one :func:`finding_kind` line; the kinds registered here, those
:mod:`mrcps.analysis.check` reports (severities decided from the paper):

=======================  ========  ===========================================================
code                     severity  meaning
=======================  ========  ===========================================================
duplicate-productions    warning   same conditions (as a set) and action: all but one redundant
never-fires              warning   a positive condition matches no action and no external
not-covered              note      a list on which nothing fires (§II allows it: the outside
                                   world, or another halting construct, keeps the system going)
cover-undecided          note      the cover check ran out of its time bound
no-externals             note      no external patterns declared: only actions reach the list
=======================  ========  ===========================================================
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from mrcps.analysis.cover import CoverResult
from mrcps.production import Condition

__all__ = [
    "COVER_UNDECIDED",
    "DUPLICATE",
    "KINDS",
    "NEVER_FIRES",
    "NOT_COVERED",
    "NO_EXTERNALS",
    "CheckReport",
    "Finding",
    "FindingKind",
    "Severity",
    "fails",
    "finding_kind",
]


class Severity(enum.Enum):
    """How much a :class:`Finding` matters; it decides the exit status of ``mrcps check``."""

    ERROR = "error"
    """The set is wrong as written: ``check`` exits 1."""
    WARNING = "warning"
    """Almost surely a mistake, though the set runs: ``check`` exits 1 only with ``--strict``."""
    NOTE = "note"
    """Worth knowing, and allowed by the paper: never changes the exit status."""


@dataclass(frozen=True)
class Finding:
    """One result of a static check.

    Attributes:
        code: the stable name of its kind (see :data:`KINDS`), e.g. ``never-fires``.
        severity: how much it matters.
        why: one line saying what was found.
        labels: the productions it is about, in file order (empty: the whole set).
        where: ``file:line`` of the first of them (or the file), once located; else the labels.
    """

    code: str
    severity: Severity
    why: str
    labels: tuple[str, ...] = ()
    where: str = ""

    def located(self, where: str) -> Finding:
        """The same finding at ``where`` (e.g. ``examples/clyde.prs:14``)."""
        return replace(self, where=where)

    def to_json(self) -> dict[str, Any]:
        """``{"code", "severity", "where", "why", "labels"}``."""
        return {
            "code": self.code,
            "severity": self.severity.value,
            "where": self.where or ", ".join(self.labels),
            "why": self.why,
            "labels": list(self.labels),
        }

    def __str__(self) -> str:
        where = self.where or ", ".join(self.labels)
        return f"{where + ': ' if where else ''}{self.severity.value}[{self.code}]: {self.why}"


@dataclass(frozen=True)
class FindingKind:
    """A kind of finding: its stable ``code``, its ``severity`` and what it means (for the docs)."""

    code: str
    severity: Severity
    meaning: str

    def at(self, why: str, labels: Sequence[str] = ()) -> Finding:
        """A finding of this kind about ``labels`` (none: the whole set)."""
        return Finding(self.code, self.severity, why, tuple(labels))


#: every registered kind of finding, by code
KINDS: dict[str, FindingKind] = {}


def finding_kind(code: str, severity: Severity, meaning: str) -> FindingKind:
    """Register a kind of finding (codes are unique and never change once published).

    Raises:
        ValueError: the code is already registered.
    """
    if code in KINDS:
        raise ValueError(f"finding code {code!r} is already registered")
    KINDS[code] = kind = FindingKind(code, severity, meaning)
    return kind


def fails(findings: Iterable[Finding], *, strict: bool = False) -> bool:
    """Whether ``findings`` fail a check: an error, or with ``strict`` a warning."""
    bad = {Severity.ERROR, Severity.WARNING} if strict else {Severity.ERROR}
    return any(f.severity in bad for f in findings)


W, N = Severity.WARNING, Severity.NOTE
DUPLICATE = finding_kind("duplicate-productions", W, "same conditions (as a set) and action: all but one redundant")
NEVER_FIRES = finding_kind("never-fires", W, "a positive condition matches no action and no external message")
NOT_COVERED = finding_kind("not-covered", N, "a list on which nothing fires: the list can empty (§II allows it)")
COVER_UNDECIDED = finding_kind("cover-undecided", N, "the cover check ran out of its time bound")
NO_EXTERNALS = finding_kind("no-externals", N, "no external patterns declared: only the set's actions reach the list")
del W, N


@dataclass(frozen=True)
class CheckReport:
    """What :func:`check_productions` found.

    Attributes:
        duplicates: groups of labels of identical productions.
        never_fire: labels of productions that can never be satisfied, with the condition to blame.
        cover: whether the single-message patterns cover {0,1}^n, with a witness when not.
        externals: the external patterns assumed.

    :attr:`findings` lists them as :class:`Finding` objects; ``ok`` is false only when one of
    them is an error (duplicates and dead productions are warnings, the cover a note).
    """

    duplicates: list[list[str]]
    never_fire: list[tuple[str, str]]
    cover: CoverResult
    externals: tuple[str, ...]
    #: per production, the positive condition that keeps it from firing (see :func:`blocking_conditions`)
    blocked: list[Condition | None] = field(default_factory=list, repr=False, compare=False)

    @property
    def findings(self) -> list[Finding]:
        """Every finding, in the order: duplicates, dead productions, externals, cover."""
        out = [
            DUPLICATE.at(f"{', '.join(g)} have the same conditions and action (all but one are redundant)", g)
            for g in self.duplicates
        ]
        out += [
            NEVER_FIRES.at(f"{lab} never fires: condition {c} matches no action and no external message", [lab])
            for lab, c in self.never_fire
        ]
        if not self.externals:
            out.append(NO_EXTERNALS.at("no external messages declared (add 'external PATTERN' lines or --external)"))
        if self.cover.undecided:
            out.append(COVER_UNDECIDED.at("cover: undecided (the solver ran out of its time bound)"))
        elif not self.cover.covered:
            out.append(
                NOT_COVERED.at(
                    f"no production fires on the list [{self.cover.witness}]; "
                    "it empties there unless the outside world posts (§II)"
                )
            )
        return out

    @property
    def ok(self) -> bool:
        """No finding is an error (warnings and notes do not count; see :func:`fails`)."""
        return not fails(self.findings)

    def to_json(self) -> dict[str, Any]:
        """The report as a JSON object (``covers``: true, false, or null when undecided)."""
        return {
            "ok": self.ok,
            "findings": [f.to_json() for f in self.findings],
            "duplicates": self.duplicates,
            "never_fire": [{"label": lab, "condition": c} for lab, c in self.never_fire],
            "covers": None if self.cover.undecided else self.cover.covered,
            "cover": self.cover.verdict,
            "uncovered_witness": self.cover.witness,
            "externals": list(self.externals),
            "cover_excluded": [],  # nothing is left out of the cover (issue 21): kept for the stable --json line
        }

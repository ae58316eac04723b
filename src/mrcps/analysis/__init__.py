"""Static analysis of production sets (paper §II): the checks of ``mrcps check``, the cover,
pass-through expansion, the agenda.

The public names are exported here (``from mrcps.analysis import check_productions``), each
imported from its module the first time it is used, so importing the package imports none of its
modules.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from mrcps._exports import lazy_exports

if TYPE_CHECKING:
    from mrcps.analysis.check import (
        KINDS,
        CheckReport,
        Finding,
        FindingKind,
        Severity,
        blocking_condition,
        blocking_conditions,
        check_productions,
        fails,
        finding_kind,
        possible_messages,
    )
    from mrcps.analysis.cover import CoverResult, covers, intersect, single_message_cover
    from mrcps.analysis.explain import (
        Agenda,
        AgendaEntry,
        ConditionMatch,
        Matches,
        agenda,
        format_agenda,
        format_matches,
        matches,
    )
    from mrcps.analysis.passthrough import expand_passthrough, expand_rules

#: per module, the public names it defines
_EXPORTS: dict[str, tuple[str, ...]] = {
    "check": (
        "KINDS",
        "CheckReport",
        "Finding",
        "FindingKind",
        "Severity",
        "blocking_condition",
        "blocking_conditions",
        "check_productions",
        "fails",
        "finding_kind",
        "possible_messages",
    ),
    "cover": ("CoverResult", "covers", "intersect", "single_message_cover"),
    "explain": (
        "Agenda",
        "AgendaEntry",
        "ConditionMatch",
        "Matches",
        "agenda",
        "format_agenda",
        "format_matches",
        "matches",
    ),
    "passthrough": ("expand_passthrough", "expand_rules"),
}

__all__ = [
    "KINDS",
    "Agenda",
    "AgendaEntry",
    "CheckReport",
    "ConditionMatch",
    "CoverResult",
    "Finding",
    "FindingKind",
    "Matches",
    "Severity",
    "agenda",
    "blocking_condition",
    "blocking_conditions",
    "check_productions",
    "covers",
    "expand_passthrough",
    "expand_rules",
    "fails",
    "finding_kind",
    "format_agenda",
    "format_matches",
    "intersect",
    "matches",
    "possible_messages",
    "single_message_cover",
]

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

"""Documented size limits, defined once and checked before any work is done.

Every size a user can ask for is bounded, so that a typo cannot make a command run for hours or
exhaust memory: a value past its limit is refused up front with a :class:`~mrcps.errors.LimitError`
naming the limit. The limits are far above anything the paper's systems need (its largest
example has a handful of robots and 5-bit messages) and above what this machine runs in seconds.

Examples:
    >>> check_limit("width", 64)
    64
    >>> check_limit("width", 5000)
    Traceback (most recent call last):
    ...
    mrcps.errors.LimitError: width 5,000 is past the limit of 1,024
"""

from __future__ import annotations

import math
from pathlib import Path

from mrcps.errors import ConfigError, LimitError

__all__ = [
    "LIMITS",
    "MAX_CAPACITY",
    "MAX_CHECKPOINT_BYTES",
    "MAX_CONTRADICTIONS",
    "MAX_DIGITS",
    "MAX_FILE_BYTES",
    "MAX_FILE_NAME",
    "MAX_FRAME",
    "MAX_GRID",
    "MAX_JOIN",
    "MAX_LABEL",
    "MAX_LABELS",
    "MAX_LOOKAHEAD_SAMPLES",
    "MAX_OCCUPANTS",
    "MAX_PAYOFF",
    "MAX_PAYOFF_WEIGHT",
    "MAX_POPULATION",
    "MAX_PRIORITY",
    "MAX_PRODUCTIONS",
    "MAX_QUEUED_BYTES",
    "MAX_QUEUED_EVENTS",
    "MAX_REASON",
    "MAX_ROBOTS",
    "MAX_ROBOT_IDS",
    "MAX_RULE_BYTES",
    "MAX_SEED",
    "MAX_SMALL_FILE_BYTES",
    "MAX_STEP",
    "MAX_SUBROUTINES",
    "MAX_TRACE_LINE_BYTES",
    "MAX_WIDTH",
    "check_finite",
    "check_limit",
]

#: message width n, in bits (a message is at most 16 64-bit words)
MAX_WIDTH = 1024
#: robots in one multi-robot system
MAX_ROBOTS = 4096
#: productions in one production set (also the expansion of a pass-through set)
MAX_PRODUCTIONS = 1_000_000
#: list capacity m
MAX_CAPACITY = 1_000_000
#: the contradictory-command pairs ``mrcps check`` lists at most (the check stops at the limit)
MAX_CONTRADICTIONS = 1000
#: the side of a simulated grid world, in cells (256 x 256 at most)
MAX_GRID = 256
#: a population (classifiers of a learning system, rats of a scenario)
MAX_POPULATION = 1_000_000
#: a step number (in a feed, or the last step of a run)
MAX_STEP = 10**12
#: the size of a rule, system or feed file read into memory, in bytes
MAX_RULE_BYTES = 256 << 20
#: the size of a scenario or program file (a larger one, or one that is not a regular file, is refused)
MAX_FILE_BYTES = 64 * 2**20
#: the size of a key, password or ``--users`` file, in bytes (a few hundred bytes a robot)
MAX_SMALL_FILE_BYTES = 1 << 20
#: one line of a trace file, in bytes (a trace is read a line at a time, so its length is not bounded)
MAX_TRACE_LINE_BYTES = 64 << 20
#: EXECUTE subroutines of one robot
MAX_SUBROUTINES = 1024
#: points sampled along one ray of the lock look-ahead (its length over half a robot's radius)
MAX_LOOKAHEAD_SAMPLES = 4096
#: the magnitude of a payoff weight: every metric count grows by at most a million a step (robots,
#: list capacity and population are bounded so), so a run of MAX_STEP steps sums to under
#: 10 metrics x 1e6 x 1e6 x 1e12 = 1e25 per robot, a payoff that stays finite (a float ends at 1.8e308)
MAX_PAYOFF_WEIGHT = 1e6
#: the magnitude of one step's payoff a judge (``--judge``) adds for a robot (finite over MAX_STEP steps likewise)
MAX_PAYOFF = 1e12
#: decimal digits of an integer read from a file (longer ones are refused before conversion)
MAX_DIGITS = 18
#: a seed (of a system or scenario file, ``--seed``, a checkpoint): what numpy's generators take as one int64
MAX_SEED = 2**63 - 1
#: occupants, and quadrants, of one simulated world (more is surely a typo, and would not fit in memory)
MAX_OCCUPANTS = 10**7
#: characters of a file name written in a system or scenario file
MAX_FILE_NAME = 4096
#: a candidate's priority lies in ``-MAX_PRIORITY .. MAX_PRIORITY - 1`` (what an int64 column holds with room)
MAX_PRIORITY = 1 << 62

# the distributed runtime's frames and queues (what one message on the network may make it hold)
#: the largest frame accepted, in bytes (a list of 1,024 robots' messages is far smaller)
MAX_FRAME = 16 << 20
#: the most robot ids one reference names (``--id 1-64``: the robots one process hosts)
MAX_ROBOT_IDS = 4096
#: the largest join frame read, in bytes (a join is about 700)
MAX_JOIN = 4096
#: the most fired labels one section of a post carries
MAX_LABELS = 1 << 16
#: the longest fired label, in characters
MAX_LABEL = 256
#: events (frames, liveliness changes) waiting for the supervisor; past it new ones are dropped
MAX_QUEUED_EVENTS = 1 << 16
#: bytes of frames waiting for the supervisor; past it new ones are dropped
MAX_QUEUED_BYTES = 256 << 20
#: the size of a checkpoint file read back (``--resume``), in bytes
MAX_CHECKPOINT_BYTES = 256 << 20
#: characters of an absence's reason kept in a checkpoint (a replayed one is cut to this)
MAX_REASON = 300

#: limit name -> maximum, as named in errors
LIMITS: dict[str, int] = {
    "width": MAX_WIDTH,
    "robots": MAX_ROBOTS,
    "productions": MAX_PRODUCTIONS,
    "capacity": MAX_CAPACITY,
    "grid": MAX_GRID,
    "population": MAX_POPULATION,
    "step": MAX_STEP,
    "file size": MAX_RULE_BYTES,
    "look-ahead samples": MAX_LOOKAHEAD_SAMPLES,
}


def check_limit(
    limit: str,
    value: int,
    *,
    path: str | Path | None = None,
    line: int | None = None,
    key: str | None = None,
    option: str | None = None,
) -> int:
    """Return ``value`` if it is at most the limit named ``limit``.

    Args:
        limit: a key of :data:`LIMITS`.
        value: the size asked for.
        path: context for the error.
        line: likewise.
        key: likewise.
        option: likewise.

    Raises:
        LimitError: ``value`` is past the limit.
    """
    maximum = LIMITS[limit]
    if value > maximum:
        raise LimitError(limit, value, maximum, path=path, line=line, key=key, option=option)
    return value


def check_finite(
    name: str,
    value: float,
    *,
    path: str | Path | None = None,
    line: int | None = None,
    key: str | None = None,
    option: str | None = None,
) -> float:
    """Return ``value`` if it is a finite number (not NaN, not infinite).

    Raises:
        ConfigError: naming ``name`` and the value.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{name} must be a number, got {value!r}", path=path, line=line, key=key, option=option)
    if not math.isfinite(value):
        raise ConfigError(
            f"{name} must be a finite number, got {value!r}", path=path, line=line, key=key, option=option
        )
    return value

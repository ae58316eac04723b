"""What robot processors post for a step, and the merge of a step's posts into the engine's candidates.

A robot processor matches its robot's productions against the routed list and posts its
candidates (message, priority, strength, order) and the labels that fired: a
:class:`RobotPosting`, whose candidates are :class:`~mrcps.selection.Candidate` tuples (a post
frame) or a batched post's structured array (fields ``m`` the message's words least significant
first, ``p`` priority, ``s`` strength, ``o`` order: :func:`mrcps.runtime.frames.cand_dtype`).
:func:`merge_postings` turns a step's postings, one per robot, into what
:meth:`mrcps.mrc.system.MRCSystem.step_with` takes: every candidate with its robot's ``group``
(0-based) and ``order`` (``group << 32 | index``), and each robot's fired labels (``None`` when
it is absent). The wire format stops here: the engine never sees a structured array. The rules
a post's candidates must keep are one rule set (:func:`candidate_faults`), asked of a whole batch
(:func:`bad_candidates`) or of one section with the reason (:func:`validate_candidates`).

Examples:
    >>> from mrcps.selection import Candidate
    >>> posts = [RobotPosting((Candidate(0b0101, 0, 1.0, 7),), ("a.r1",)), None]
    >>> cands, fired = merge_postings(posts, width=4)
    >>> [(c.message, c.group, c.order) for c in cands], fired
    ([(5, 0, 7)], [('a.r1',), None])
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from mrcps.candidates import group_of, index_of, order_of
from mrcps.limits import MAX_PRIORITY
from mrcps.mrc.tags import TagLayout
from mrcps.runtime.protocol import FrameError
from mrcps.selection import Candidate, CandidateColumns

__all__ = [
    "ORDER",
    "OWNER",
    "PRIORITY",
    "ROBOT",
    "STRENGTH",
    "WIDTH",
    "RobotPosting",
    "bad_candidates",
    "candidate_faults",
    "merge_postings",
    "validate_candidates",
]


class RobotPosting(NamedTuple):
    """What one robot processor posts for a step.

    Attributes:
        candidates: its candidates: tuples (a post frame's), or a batched post's structured array.
        fired: the labels of its productions that fired.
    """

    candidates: tuple[Candidate, ...] | np.ndarray
    fired: tuple[str, ...]


def merge_postings(
    postings: Sequence[RobotPosting | None], width: int
) -> tuple[CandidateColumns | list[Candidate], list[tuple[str, ...] | None]]:
    """A step's postings (robot ``k``'s at index ``k - 1``, ``None`` when absent) as the engine's
    candidates, each robot's group and the order's robot bits set, and each robot's fired labels.

    Args:
        postings: the step's postings.
        width: the message width: up to 64 bits the candidates are columns, else tuples.
    """
    fired = [tuple(p.fired) if p else None for p in postings]
    if width <= 64:
        return _columns(postings), fired
    out: list[Candidate] = []
    for j, p in enumerate(postings):
        if p:
            out += [c._replace(group=j, order=order_of(j, index_of(c.order))) for c in _tuples(p.candidates)]
    return out, fired


def _columns(postings: Sequence[RobotPosting | None]) -> CandidateColumns:
    """Every posting's candidates (one-word messages) as columns, each robot's group and order set."""
    parts, groups = [], []
    structured = [p.candidates for p in postings if p and isinstance(p.candidates, np.ndarray)]
    if structured and len(structured) == sum(1 for p in postings if p):  # batched posts only: one concatenation
        dtypes = {c.dtype for c in structured}
        whole = (  # one dtype (the usual case): joined as bytes, which skips numpy's field promotion
            np.frombuffer(b"".join(c.tobytes() for c in structured), dtype=structured[0].dtype)
            if len(dtypes) == 1
            else np.concatenate(structured)
        )
        parts.append((whole["m"][:, 0], whole["p"], whole["s"], whole["o"]))
        groups = [(j, len(p.candidates)) for j, p in enumerate(postings) if p]
    else:
        for j, p in enumerate(postings):
            if not p:
                continue
            c = p.candidates
            if isinstance(c, np.ndarray):  # a batched post's structured array (message words, p, s, o)
                parts.append((c["m"][:, 0], c["p"], c["s"], c["o"]))
            else:
                parts.append(
                    (
                        np.array([x.message for x in c], dtype=np.uint64),
                        np.array([x.priority for x in c], dtype=np.int64),
                        np.array([x.strength for x in c], dtype=np.float64),
                        np.array([x.order for x in c], dtype=np.uint64),
                    )
                )
            groups.append((j, len(c)))
    if not parts:  # every robot absent (or silent): no candidates, not a failure
        parts.append((np.zeros(0, np.uint64), np.zeros(0, np.int64), np.zeros(0, np.float64), np.zeros(0, np.uint64)))
    message, priority, strength, order = (np.concatenate(col) for col in zip(*parts, strict=True))
    group = np.repeat(np.array([j for j, _ in groups], dtype=np.int64), [n for _, n in groups])
    order = order_of(group.astype(np.uint64), index_of(order.astype(np.uint64)))
    return CandidateColumns(
        message.astype(np.uint64, copy=False),
        priority.astype(np.int64, copy=False),
        strength.astype(np.float64, copy=False),
        order,
        group,
    )


def _tuples(c: Sequence[Candidate] | np.ndarray) -> Sequence[Candidate]:
    """A posting's candidates as tuples (a batched post's structured array converted)."""
    if not isinstance(c, np.ndarray):
        return c
    messages = [sum(int(w) << (64 * i) for i, w in enumerate(row)) for row in c["m"].tolist()]
    return [Candidate(*t) for t in zip(messages, c["p"].tolist(), c["s"].tolist(), c["o"].tolist(), strict=True)]


#: why a candidate is refused, in the order the rules are checked (0: it is not)
ROBOT, WIDTH, OWNER, STRENGTH, PRIORITY, ORDER = range(1, 7)


def candidate_faults(cands: np.ndarray, robots: np.ndarray | int, layout: TagLayout) -> np.ndarray:
    """Per candidate (``robots``: each one's poster, or one robot for all), the first rule it breaks,
    as ``int8`` (0: none; :data:`ROBOT` … :data:`ORDER`, the order the rules are checked in): a robot
    in 1..r, a message of the system's width, in a segment its robot may write (the ownership table,
    :meth:`~mrcps.mrc.tags.TagLayout.writable`), a finite strength, a priority in ``[-2**62, 2**62)``,
    an order naming one of its robot's productions (``order >> 32 == k - 1``). All candidates at
    once; messages of more than 64 bits are checked one by one."""
    n, width = len(cands), layout.width
    fault = np.zeros(n, dtype=np.int8)
    if not n:
        return fault
    robot = np.broadcast_to(np.asarray(robots, dtype=np.int64), (n,))
    known = (robot >= 1) & (robot <= layout.robots)
    if cands["m"].shape[1] == 1:
        m = cands["m"][:, 0]
        wide = (m >> np.uint64(width)) != 0 if width < 64 else np.zeros(n, dtype=np.bool_)
        owned = layout.writable("robot", robot, m)
    else:
        messages = [sum(int(w) << (64 * j) for j, w in enumerate(row)) for row in cands["m"].tolist()]
        wide = np.array([v >> width != 0 for v in messages], dtype=np.bool_)
        owned = np.array(
            [
                ok and layout.refusal("robot", k, v) is None
                for k, v, ok in zip(robot.tolist(), messages, known.tolist(), strict=True)
            ],
            dtype=np.bool_,
        )
    rules = (
        (~known, ROBOT),
        (wide, WIDTH),
        (~owned, OWNER),
        (~np.isfinite(cands["s"]), STRENGTH),
        ((cands["p"] < -MAX_PRIORITY) | (cands["p"] >= MAX_PRIORITY), PRIORITY),
        (group_of(cands["o"]).astype(np.int64) != robot - 1, ORDER),
    )
    for broken, code in reversed(rules):  # the first rule broken is the one kept
        fault[broken] = code
    return fault


def bad_candidates(cands: np.ndarray, robots: np.ndarray, layout: TagLayout) -> np.ndarray:
    """Per candidate of a whole batch (``robots``: each one's poster), whether it breaks a rule of
    :func:`candidate_faults` (all at once: one pass for every robot of a worker)."""
    return np.asarray(candidate_faults(cands, robots, layout) != 0, dtype=np.bool_)


def validate_candidates(cands: np.ndarray, robot: int, layout: TagLayout) -> None:
    """Check a section's candidates as :func:`~mrcps.runtime.frames.parse_post` does, all at once (the rules of
    :func:`candidate_faults`, what :func:`bad_candidates` flags, with the reason).

    Raises:
        FrameError: naming the first rule broken (for ownership, by the first candidate breaking it).
    """
    if not 1 <= robot <= layout.robots:
        raise FrameError(f"unknown robot id {robot} (the system has 1..{layout.robots})")
    fault = candidate_faults(cands, robot, layout)
    if not fault.any():
        return
    code = int(fault[fault > 0].min())
    if code == WIDTH:
        raise FrameError(f"a candidate is not a {layout.width}-bit message")
    if code == OWNER:
        row = cands["m"][int(np.argmax(fault == code))].tolist()
        raise FrameError(layout.refusal("robot", robot, sum(int(w) << (64 * j) for j, w in enumerate(row))) or "")
    what = {
        STRENGTH: "strength must be a finite number",
        PRIORITY: "priority must be an integer in [-2**62, 2**62)",
        ORDER: "order is not one of its productions",
    }
    raise FrameError(f"robot {robot}: a candidate's {what[code]}")

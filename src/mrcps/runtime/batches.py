"""Verifying posts: a robot's own post, and a worker's batched post (heads, MACs, sections).

A batched post (:func:`mrcps.runtime.frames.encode_batch_array`) carries one section per hosted
robot. The sections' heads are checked all at once (robot, live session, step) and every
candidate too; the usual batch (every section fine, from live robots above suspicion) is verified
by its own tag under a key only the holder of all their session keys can make
(:func:`~mrcps.runtime.frames.batch_key`), and its postings are taken as they are. Otherwise each
section is verified alone: a section refused is said why (or its ended session's processor told
to join again), and the others count.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from mrcps.limits import MAX_LABEL, MAX_LABELS
from mrcps.mrc.tags import TagLayout
from mrcps.runtime.admissions import Admissions
from mrcps.runtime.attendance import Attendance
from mrcps.runtime.frames import (
    BatchColumns,
    bad_candidates,
    batch_key,
    check_tag,
    decode_batch_columns,
    parse_post,
    section_mac,
    validate_candidates,
)
from mrcps.runtime.gathering import Inbox
from mrcps.runtime.postings import RobotPosting
from mrcps.runtime.protocol import FrameError, Keys, short
from mrcps.runtime.ratelimit import RefusalLog
from mrcps.runtime.session import open_robot_frame
from mrcps.runtime.sessions import Session, SessionTable

__all__ = ["BatchKey", "PostVerifier"]


class BatchKey(NamedTuple):
    """The key a worker's batches verified under, kept while its robots and sessions stay the same."""

    robots: tuple[int, ...]
    sessions: tuple[Session, ...]
    key: bytes


class PostVerifier:
    """Verifies the posts that arrive for the step being gathered and hands the good ones on.

    Args:
        keys: the system's keys.
        layout: the system's tag layout.
        table: the session table (whose key signs which robot's posts).
        attendance: who is live.
        inbox: where verified posts go (and the step they must be for).
        admissions: tells a processor whose session ended why its post is refused.
        log: the refusal lines.
    """

    def __init__(
        self,
        keys: Keys,
        layout: TagLayout,
        table: SessionTable,
        attendance: Attendance,
        inbox: Inbox,
        admissions: Admissions,
        log: RefusalLog,
    ) -> None:
        self.keys, self.layout, self.table, self.attendance = keys, layout, table, attendance
        self.inbox, self.admissions, self.log = inbox, admissions, log
        self._batch_keys: dict[int, BatchKey] = {}

    def post(self, k: int, payload: bytes) -> None:
        """Robot ``k``'s own post: opened under its live session's key and parsed, else refused."""
        where = self.keys.robot(k, "post")
        session = self.table.get(k)
        try:
            body = open_robot_frame(session.key if session else None, where, payload)
            posting = parse_post(
                body,
                system=self.keys.system,
                key_robot=k,
                expected_step=self.inbox.expected,
                nonce=session.nonce if session else None,
                layout=self.layout,
            )
        except FrameError as exc:
            if not self.admissions.notify_ended_post(k, payload):
                self.log.refuse(f"refused a post from robot {k}: {exc}")
            return
        assert session is not None  # a post opens only under a session's key
        self.inbox.accept(k, session, posting)

    def batch(self, key: str, payload: bytes) -> None:
        """A worker's batched post on ``key`` (``worker/<b>/post``): its good sections handed on."""
        n = self.table.robots
        w = self.keys.robot_of(key, "worker", n)
        if w is None:
            self.log.refuse(f"refused a batched post on {short(key)}: unknown worker batch")
            return
        where = self.keys.key("worker", w, "post")
        try:
            cols = decode_batch_columns(payload, self.keys.system, self.layout.width)
            if cols.worker != w:
                raise FrameError(f"a batched post on worker {w}'s key claims to come from worker {cols.worker}")
        except FrameError as exc:
            self.log.refuse(f"refused a batched post on {short(key)}: {exc}")
            return
        # the sections' heads checked all at once: robot, live session, step; every candidate too
        robot = cols.robot
        live = self.table.live_nonce(robot, cols.nonce)
        timely = cols.section_step == self.inbox.expected
        start, stop = cols.start, cols.stop
        counts = np.asarray(stop, dtype=np.int64) - np.asarray(start, dtype=np.int64)
        bad = bad_candidates(cols.candidates, np.repeat(robot, counts), self.layout)
        broken = np.zeros(len(robot), dtype=np.bool_)
        if bad.any():
            broken[np.searchsorted(stop, np.flatnonzero(bad), side="right")] = True
        fine = live & timely & ~broken
        prefix = where.encode() + b"\0"
        cands, accept = cols.candidates, self.inbox.accept
        every = cols.all_labels()  # the labels decoded and bounded once for the batch, when they can be
        ks = robot.tolist()
        held = [self.table.get(k) if ok else None for k, ok in zip(ks, fine.tolist(), strict=True)]
        live_held = [s for s in held if s is not None]
        if (
            every is not None
            and len(live_held) == len(held)
            and self.attendance.live.issuperset(ks)
            and all(s.suspect is None for s in live_held)
            and self._batch_signed(w, cols, ks, live_held, prefix)
        ):
            # the usual batch: every section fine, from a live robot above suspicion, and signed
            # (its own tag verifies under a key only the holder of all their session keys can
            # make); accepting each posting alone would change nothing else. The candidates stay
            # the frame's structured array, one slice a robot: the merge takes them as columns
            self.inbox.accept_all(
                ks, list(map(RobotPosting, [cands[a:b] for a, b in zip(start, stop, strict=True)], every))
            )
            return
        # some section is not as the usual batch's: each is checked alone
        signed = cols.tags_match([section_mac(s.key, prefix) if s is not None else None for s in held])
        for i, (k, a, b_, session, ok) in enumerate(zip(ks, start, stop, held, signed, strict=True)):
            if session is None or not ok:
                self._section_refused(prefix, cols, i, bool(live[i]))
                continue
            if every is not None:
                labels = every[i]
            else:
                try:
                    labels = cols.labels(i)
                    if len(labels) > MAX_LABELS or max(map(len, labels), default=0) > MAX_LABEL:
                        raise FrameError("too many or too long fired labels")
                except FrameError as exc:
                    self.log.refuse(f"refused a post from robot {k}: {exc}")
                    continue
            # the candidates stay the frame's structured array: the merge takes them as columns
            accept(k, session, RobotPosting(cands[a:b_], labels))

    def _batch_signed(
        self, w: int, cols: BatchColumns, robots: list[int], sessions: list[Session], where: bytes
    ) -> bool:
        """Whether batch ``cols`` carries its own good tag under the key of these robots' sessions
        (:func:`~mrcps.runtime.frames.batch_key`). The key is kept per worker once a batch has
        verified under it, while the worker's robots and sessions stay the same (so frames
        nobody signed cannot crowd the real workers' keys out)."""
        cached = self._batch_keys.get(w)
        if (
            cached is not None
            and cached.robots == tuple(robots)
            and all(a is b for a, b in zip(cached.sessions, sessions, strict=True))
        ):
            return cols.batch_signed(cached.key, where)
        key = batch_key(robots, [s.key for s in sessions])
        if not cols.batch_signed(key, where):
            return False
        if w in self._batch_keys or len(self._batch_keys) < 4 * self.table.robots + 16:
            self._batch_keys[w] = BatchKey(tuple(robots), tuple(sessions), key)
        return True

    def _section_refused(self, where: bytes, cols: BatchColumns, i: int, live: bool) -> None:
        """Why section ``i`` of a batch is refused (found again for it alone), said or counted."""
        n, expected = self.table.robots, self.inbox.expected
        k, nonce = int(cols.robot[i]), f"{int(cols.nonce[i]):016x}"
        signed, tag = cols.signed(i), cols.tag[i]
        session = self.table.get(k) if 1 <= k <= n else None
        if session is None or not live or not check_tag(session.key, where, signed, tag):
            if not 1 <= k <= n:
                self.log.refuse(f"refused a post in a batch for robot {k}: unknown robot id (the system has 1..{n})")
            elif not self.admissions.notify_ended(k, nonce, lambda key: check_tag(key, where, signed, tag)):
                self.log.refuse(f"refused a post from robot {k}: not signed by its live session")
            return
        try:
            step = int(cols.section_step[i])
            if step != expected:
                stale = "stale" if step < expected else "future"
                raise FrameError(f"{stale} step {step} (expected {expected})")
            validate_candidates(cols.candidates[cols.start[i] : cols.stop[i]], k, self.layout)
            raise FrameError("a candidate breaks a rule of the wire")  # not reached: it raised
        except FrameError as exc:
            self.log.refuse(f"refused a post from robot {k}: {exc}")

"""Joins, welcomes and refusals: how a robot processor's session begins, and how it is told it ended.

A join is checked cheaply first (a repeat of the live session's join is answered again, a second
process for a live slot is refused, a takeover must be signed by the live session's key); only a
free slot or a proven takeover costs the key exchange (two 2048-bit modexps,
:meth:`mrcps.runtime.session.KeyPair.session_key`). A processor whose session ended and that still
signs with its key is sent a notice, at most twice a second, so it joins again.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from mrcps.limits import MAX_JOIN
from mrcps.runtime.attendance import Attendance
from mrcps.runtime.frames import HEADER
from mrcps.runtime.protocol import FrameError, Keys, decode, encode
from mrcps.runtime.ratelimit import Budget, RefusalLog
from mrcps.runtime.session import ROBOT_TAG, KeyPair, open_robot_frame, supervisor_frame
from mrcps.runtime.sessions import Session, SessionTable
from mrcps.runtime.transport import Transport

__all__ = ["JOIN_BURST", "JOIN_RATE", "MAX_JOIN", "NOTICE_INTERVAL", "SIGNED_REFUSALS_PER_SECOND", "Admissions"]

JOIN_BURST = 8
"""Joins one robot's key (``robot/<k>/join``; every other join key shares one) may send at once."""
JOIN_RATE = 4.0
"""Joins a second each key is refilled with (a robot processor sends one every 0.25 s until it is
answered); joins past the burst and the rate are dropped before they are queued, and counted in
``dropped_events``, so a join flood costs the steps a few microseconds a join."""
SIGNED_REFUSALS_PER_SECOND = 10.0
"""Refusals signed with the supervisor's long-term key (one modexp each) answered a second, in all."""
NOTICE_INTERVAL = 0.5
"""Seconds between two notices to the same ended session's processor, at least."""


class Admissions:
    """The session protocol of a supervisor: joins answered, ended sessions' processors told.

    Args:
        transport: the supervisor's connection.
        keys: the system's keys.
        table: the session table it keeps.
        attendance: who is live (a joined robot is).
        log: the event and refusal lines.
        about: the welcome's fields for robot ``k`` beyond the session's (the supervisor's id, the
            robot's name and programs, the system's settings), in the order they are sent.
        key: the supervisor's long-term key pair (robots pin its public value), else ``None``: a
            fresh one per join.
        refusals: the budget of refusals signed with ``key`` (one bucket, 0).
    """

    def __init__(
        self,
        transport: Transport,
        keys: Keys,
        table: SessionTable,
        attendance: Attendance,
        log: RefusalLog,
        about: Callable[[int], dict[str, Any]],
        key: KeyPair | None = None,
        refusals: Budget | None = None,
    ) -> None:
        self.transport, self.keys, self.table, self.attendance, self.log = transport, keys, table, attendance, log
        self._about, self._key = about, key
        self._refusals = refusals or Budget(SIGNED_REFUSALS_PER_SECOND, SIGNED_REFUSALS_PER_SECOND)

    def join(self, k: int, payload: bytes) -> None:
        """A join for robot ``k``: the cheap checks first (a repeat of the live session's join, a
        second process for a live slot, a takeover that does not prove itself), then, for a free
        slot or a proven takeover only, the key exchange (two 2048-bit modexps)."""
        where = self.keys.robot(k, "join")
        try:
            if len(payload) > MAX_JOIN:
                raise FrameError(f"a join of {len(payload)} bytes is over the {MAX_JOIN}-byte limit")
            obj = decode(payload[ROBOT_TAG:])
            nonce, previous = obj.get("nonce"), obj.get("previous")
            if obj.get("robot") != k or not isinstance(nonce, str) or not 1 <= len(nonce) <= 64:
                raise FrameError("a join needs the robot's id and a nonce")
        except FrameError as exc:
            self.log.refuse(f"refused a join frame for robot {k}: {exc}")
            return
        current = self.table.get(k)
        if current is not None and current.nonce == nonce:  # a repeated join: answer again
            self.transport.put(self.keys.robot(k, "welcome"), current.welcome)
            return
        if current is not None and not (previous == current.nonce and proves(current, where, payload)):
            self.log.refuse(f"refused a second process claiming robot {k}: robot {k} is already live")
            self._answer_refusal(k, nonce, obj.get("dh"), f"robot {k} is already live")
            return
        keypair = self._key or KeyPair()
        try:
            key = keypair.session_key(obj.get("dh"), f"{self.keys.system}/{k}/{nonce}")
        except FrameError as exc:
            self.log.refuse(f"refused a join frame for robot {k}: {exc}")
            return
        welcome = self._welcome_frame(k, nonce, keypair, key)
        batch = obj.get("batch")
        if type(batch) is not int or not 1 <= batch <= self.table.robots:
            batch = k
        self.table.begin(k, Session(nonce, key, welcome, batch, obj.get("program") is True))
        self.attendance.join(k)
        again = " again" if current is not None else ""
        self.log.say(f"robot {k} ({self.attendance.names[k - 1]}) joined{again}")
        self.transport.put(self.keys.robot(k, "welcome"), welcome)

    def _answer_refusal(self, k: int, nonce: str, dh: object, reason: str) -> None:
        """Tell a refused joiner why. Unsigned without a long-term key (a tag under a fresh key
        would prove nothing: anyone can make one, and a robot that pins no key reads an unsigned
        refusal); with one, signed for robots that pin it, at most
        :data:`SIGNED_REFUSALS_PER_SECOND` a second (each costs a modexp; the rest go unanswered)."""
        refusal: dict[str, Any] = {"robot": k, "nonce": nonce, "accepted": False, "reason": reason}
        where = self.keys.robot(k, "welcome")
        keys: dict[int, bytes] = {}
        if self._key is not None:
            if not self._refusals.take(0, time.monotonic()):
                return
            try:
                keys[k] = self._key.session_key(dh, f"{self.keys.system}/{k}/{nonce}")
            except FrameError:
                return  # no public value to answer to
            refusal["dh"] = self._key.public_hex
        self.transport.put(where, supervisor_frame(keys, where, encode(refusal)))

    def _welcome_frame(self, k: int, nonce: str, keypair: KeyPair, key: bytes) -> bytes:
        body = {"robot": k, "nonce": nonce, "accepted": True, "reason": None, "dh": keypair.public_hex}
        body.update(self._about(k))
        return supervisor_frame({k: key}, self.keys.robot(k, "welcome"), encode(body))

    def notify_ended_post(self, k: int, payload: bytes) -> bool:
        """Whether a post refused for robot ``k`` came from a kept ended session of it, signed with
        that session's key (its processor is then told why: :meth:`notify_ended`)."""
        body = payload[ROBOT_TAG:]
        if len(body) < HEADER.size:
            return False
        nonce = HEADER.unpack_from(body)[7].hex()
        where = self.keys.robot(k, "post")

        def signed(key: bytes) -> bool:
            try:
                open_robot_frame(key, where, payload)
            except FrameError:
                return False
            return True

        return self.notify_ended(k, nonce, signed)

    def notify_ended(self, k: int, nonce: str, signed: Callable[[bytes], bool]) -> bool:
        """Tell a processor whose session ended (and who still signs with its key) why, so it rejoins.

        Args:
            k: the robot.
            nonce: the session id the refused frame names.
            signed: whether the frame is signed with a key.

        Returns:
            Whether the frame was that ended session's (counted as refused, its processor told at
            most every :data:`NOTICE_INTERVAL` seconds).
        """
        ended = self.table.ended(k, nonce)
        if ended is None or not signed(ended.key):
            return False
        self.log.count()
        now = time.monotonic()
        if now - ended.told >= NOTICE_INTERVAL:
            self.table.told(k, nonce, now)
            self.log.say(f"refused a post from robot {k}'s ended session: {ended.reason}; told it to join again")
            notice = encode({"robot": k, "nonce": nonce, "reason": ended.reason})
            where = self.keys.robot(k, "notice")
            self.transport.put(where, supervisor_frame({k: ended.key}, where, notice))
        return True

    def end(self, k: int, why: str, step: int) -> None:
        """End robot ``k``'s live session at the list of ``step`` (its robot is absent from now)."""
        self.table.end(k, f"marked absent at step {step}: {why}")
        self.attendance.session_ended(k, why, step)


def proves(session: Session, where: str, payload: bytes) -> bool:
    """Whether a join is signed by ``session``'s key (the same processor starting a new session)."""
    try:
        open_robot_frame(session.key, where, payload)
    except FrameError:
        return False
    return True

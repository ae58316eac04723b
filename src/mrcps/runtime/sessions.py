"""The supervisor's session table: each robot's live session, and the sessions that ended.

A robot processor's session begins when the supervisor accepts its join (the key agreed then signs
every frame of it) and ends when the processor dies; an ended session's key is kept a while, so a
processor that still signs with it (it stalled past its death) is told why it is refused and
rejoins. The table is plain state: :mod:`mrcps.runtime.admissions` speaks the protocol around it.
"""

from __future__ import annotations

import dataclasses
from collections import OrderedDict
from collections.abc import Iterator, Mapping
from typing import NamedTuple

import numpy as np

__all__ = ["Ended", "Session", "SessionTable", "nonce_value"]


@dataclasses.dataclass
class Session:
    """A robot processor's accepted session: its public id (the nonce), its key, its welcome.

    Args:
        nonce: the session's public id (the join's nonce).
        key: the session key agreed at join.
        welcome: the welcome frame that answered the join (sent again for a repeated join).
        batch: the worker batch its routed lists and batched posts go by.
        own_program: it runs a program of its own: it gets the whole list.
        suspect: the gather during which its liveliness token went away (``None``: above suspicion).
    """

    nonce: str
    key: bytes
    welcome: bytes
    batch: int
    own_program: bool = False
    suspect: int | None = None

    def suspected(self, gather: int) -> None:
        """Its liveliness token went away during gather ``gather`` (the first time counts)."""
        if self.suspect is None:
            self.suspect = gather

    def cleared(self, gather: int) -> None:
        """It posted during gather ``gather``: alive, if its token went away in an earlier one."""
        if self.suspect is not None and self.suspect < gather:
            self.suspect = None


class Ended(NamedTuple):
    """An ended session: its key, why it ended, when its processor was last told (monotonic
    seconds; 0: never) and the worker batch it was in."""

    key: bytes
    reason: str
    told: float
    batch: int


class SessionTable:
    """Every robot's live session and the last ended ones, with a version that changes whenever a
    session begins or ends (what is routed and signed for whom is kept until it does).

    Args:
        robots: the system's robot count (robots 1…r).

    Examples:
        >>> t = SessionTable(2)
        >>> t.begin(1, Session("00000000000000ab", b"k1", b"w", batch=1))
        >>> t.live_nonce(np.array([1, 2]), np.array([0xAB, 0xAB], dtype=np.uint64)).tolist()
        [True, False]
        >>> ended = t.end(1, "gone")
        >>> t.get(1), t.ended(1, ended.nonce).reason, t.signed_keys(), t.version
        (None, 'gone', {1: b'k1'}, 2)
    """

    def __init__(self, robots: int) -> None:
        self.robots = robots
        self._live: dict[int, Session] = {}
        self._nonce_of = np.zeros(robots + 1, dtype=np.uint64)  # each live session's id as a number (0: none)
        self._ended: OrderedDict[tuple[int, str], Ended] = OrderedDict()  # (robot, nonce) -> its end
        self._version = 0

    @property
    def live(self) -> Mapping[int, Session]:
        """Each robot's live session (robot -> session), in the order they began."""
        return self._live

    @property
    def version(self) -> int:
        """Changes whenever a session begins or ends."""
        return self._version

    @property
    def limit(self) -> int:
        """How many ended sessions are kept (the oldest go first)."""
        return 4 * self.robots + 16

    def get(self, k: int) -> Session | None:
        """Robot ``k``'s live session, if it has one."""
        return self._live.get(k)

    def begin(self, k: int, session: Session) -> None:
        """Robot ``k``'s new session (replacing its live one, if any)."""
        self._live[k] = session
        self._nonce_of[k] = nonce_value(session.nonce)
        self._version += 1

    def end(self, k: int, reason: str) -> Session:
        """End robot ``k``'s live session, kept as ended with ``reason``; the session it was.

        Raises:
            KeyError: robot ``k`` has no live session.
        """
        session = self._live.pop(k)
        self._nonce_of[k] = 0
        self._version += 1
        self._ended[(k, session.nonce)] = Ended(session.key, reason, 0.0, session.batch)
        while len(self._ended) > self.limit:
            self._ended.popitem(last=False)
        return session

    def ended(self, k: int, nonce: str) -> Ended | None:
        """Robot ``k``'s ended session ``nonce``, if it is kept."""
        return self._ended.get((k, nonce))

    def told(self, k: int, nonce: str, when: float) -> None:
        """The processor of robot ``k``'s ended session ``nonce`` was told why at ``when``."""
        self._ended[(k, nonce)] = self._ended[(k, nonce)]._replace(told=when)

    def ended_sessions(self) -> Iterator[tuple[int, Ended]]:
        """Every kept ended session (robot, its end), the oldest first."""
        for (k, _), end in self._ended.items():
            yield k, end

    def live_nonce(self, robots: np.ndarray, nonces: np.ndarray) -> np.ndarray:
        """Elementwise: whether robot ``robots[i]`` (any integer) has a live session whose id, as a
        number (:func:`nonce_value`), is ``nonces[i]`` (never for 0)."""
        known = (robots >= 1) & (robots <= self.robots)
        live: np.ndarray = known & (self._nonce_of[np.where(known, robots, 0)] == nonces) & (nonces != 0)
        return live

    def signed_keys(self) -> dict[int, bytes]:
        """The keys a frame for every robot processor is signed with: each live session's, and the
        last ended session's of each free slot (a stalled processor answers with its old key and is
        told why it is refused)."""
        keys = {k: end.key for k, end in self.ended_sessions() if k not in self._live}
        keys.update({k: s.key for k, s in self._live.items()})
        return keys


def nonce_value(nonce: str) -> int:
    """A session id's value as a batched post's section carries it (0 when it cannot be one).

    Examples:
        >>> nonce_value("00000000000000ff"), nonce_value("ff"), nonce_value("zzzzzzzzzzzzzzzz")
        (255, 0, 0)
    """
    try:
        return int(nonce, 16) if len(nonce) == 16 else 0  # 16 hex digits: below 2**64
    except ValueError:
        return 0

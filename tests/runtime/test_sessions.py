"""The session table and the join protocol alone: real key exchanges and frames over the
in-process bus, without a supervisor."""

from __future__ import annotations

import io

import numpy as np

from mrcps.runtime.admissions import Admissions
from mrcps.runtime.attendance import Attendance
from mrcps.runtime.protocol import Keys, decode, encode
from mrcps.runtime.ratelimit import RefusalLog
from mrcps.runtime.session import KeyPair, open_supervisor_frame, robot_frame
from mrcps.runtime.sessions import Session, SessionTable, nonce_value
from mrcps.runtime.transport import InProcessBus, InProcessTransport

KEYS = Keys("s")
NONCE = "00000000000000a1"


def _session(nonce: str = NONCE, key: bytes = b"k" * 32, batch: int = 1) -> Session:
    return Session(nonce, key, b"welcome", batch)


def test_a_begun_session_is_live_and_its_nonce_matches_only_its_robot() -> None:
    t = SessionTable(3)
    t.begin(2, _session())
    robots = np.array([2, 1, 2, 9, -1, 0])
    nonces = np.array([0xA1, 0xA1, 0xA2, 0xA1, 0xA1, 0], dtype=np.uint64)
    assert t.live_nonce(robots, nonces).tolist() == [True, False, False, False, False, False]
    assert t.get(2) is not None and t.get(2) is t.live[2] and t.get(1) is None


def test_a_nonce_that_is_not_16_hex_digits_never_matches_a_section() -> None:
    t = SessionTable(1)
    t.begin(1, _session(nonce="not-hex"))
    assert nonce_value("not-hex") == 0
    assert t.live_nonce(np.array([1]), np.array([0], dtype=np.uint64)).tolist() == [False]


def test_an_ended_session_is_kept_with_its_reason_and_its_processor_told_once_recorded() -> None:
    t = SessionTable(2)
    t.begin(1, _session())
    ended = t.end(1, "marked absent at step 3: gone")
    assert t.get(1) is None and t.live_nonce(np.array([1]), np.array([0xA1], dtype=np.uint64)).tolist() == [False]
    end = t.ended(1, ended.nonce)
    assert end is not None and (end.reason, end.told, end.batch) == ("marked absent at step 3: gone", 0.0, 1)
    t.told(1, ended.nonce, 12.5)
    assert t.ended(1, ended.nonce).told == 12.5  # type: ignore[union-attr]
    assert t.ended(1, "another") is None


def test_the_table_keeps_at_most_its_limit_of_ended_sessions_the_oldest_going_first() -> None:
    t = SessionTable(1)
    for i in range(t.limit + 5):
        t.begin(1, _session(nonce=f"{i:016x}"))
        t.end(1, f"end {i}")
    kept = [end.reason for _, end in t.ended_sessions()]
    assert len(kept) == t.limit and kept[0] == "end 5" and kept[-1] == f"end {t.limit + 4}"


def test_frames_for_everyone_are_signed_for_live_sessions_and_each_free_slots_last_ended_one() -> None:
    t = SessionTable(3)
    t.begin(1, _session(key=b"old1"))
    t.end(1, "x")
    t.begin(1, _session(key=b"new1"))
    t.begin(2, _session(key=b"old2"))
    t.end(2, "x")
    t.begin(2, _session(nonce="00000000000000b2", key=b"mid2"))
    t.end(2, "x")
    assert t.signed_keys() == {1: b"new1", 2: b"mid2"}


def test_the_version_changes_whenever_a_session_begins_or_ends() -> None:
    t = SessionTable(1)
    seen = {t.version}
    t.begin(1, _session())
    seen.add(t.version)
    t.end(1, "x")
    seen.add(t.version)
    t.told(1, NONCE, 1.0)  # telling changes no route
    assert len(seen) == 3 and t.version in seen


def test_a_suspicion_is_dated_by_the_first_gather_and_cleared_only_by_a_later_post() -> None:
    s = _session()
    s.suspected(4)
    s.suspected(5)
    assert s.suspect == 4
    s.cleared(4)  # a post of the same gather proves nothing
    assert s.suspect == 4
    s.cleared(5)
    assert s.suspect is None


class _Desk:
    """Admissions over a real in-process bus, with a long-term key, and what it sends."""

    def __init__(self) -> None:
        bus = InProcessBus()
        self.out = io.StringIO()
        self.key = KeyPair()
        self.table = SessionTable(2)
        self.log = RefusalLog(self.out)
        self.attendance = Attendance(["bot1", "bot2"], self.log.say)
        t, about = InProcessTransport(bus), lambda k: {"name": f"bot{k}"}
        self.admissions = Admissions(t, KEYS, self.table, self.attendance, self.log, about, self.key)
        self.sent: list[tuple[str, bytes]] = []
        InProcessTransport(bus).subscribe(KEYS.key("robot", "*", "*"), lambda k, p: self.sent.append((k, p)))


def _join(k: int, me: KeyPair, nonce: str = NONCE, **more: object) -> bytes:
    return b"\0" * 32 + encode({"robot": k, "nonce": nonce, "dh": me.public_hex, "batch": k, **more})


def test_a_join_for_a_free_slot_is_welcomed_under_the_agreed_key() -> None:
    desk, me = _Desk(), KeyPair()
    desk.admissions.join(1, _join(1, me))
    where, frame = desk.sent[-1]
    assert where == KEYS.robot(1, "welcome")
    key = me.session_key(desk.key.public_hex, f"s/1/{NONCE}")
    body = decode(open_supervisor_frame(1, key, where, frame))
    assert (body["accepted"], body["nonce"], body["name"], body["dh"]) == (True, NONCE, "bot1", desk.key.public_hex)
    session = desk.table.get(1)
    assert session is not None and session.key == key and 1 in desk.attendance.live
    assert desk.out.getvalue() == "robot 1 (bot1) joined\n"


def test_a_repeated_join_is_answered_with_the_same_welcome() -> None:
    desk, me = _Desk(), KeyPair()
    desk.admissions.join(1, _join(1, me))
    desk.admissions.join(1, _join(1, me))
    assert desk.sent[0] == desk.sent[1] and desk.out.getvalue().count("joined") == 1


def test_a_second_process_for_a_live_slot_is_refused_with_a_signed_reason() -> None:
    desk, me, other = _Desk(), KeyPair(), KeyPair()
    desk.admissions.join(2, _join(2, me))
    desk.admissions.join(2, _join(2, other, nonce="00000000000000ff"))
    where, frame = desk.sent[-1]
    key = other.session_key(desk.key.public_hex, "s/2/00000000000000ff")
    body = decode(open_supervisor_frame(2, key, where, frame))
    assert body == {"robot": 2, "nonce": "00000000000000ff", "accepted": False, "reason": "robot 2 is already live",
                    "dh": desk.key.public_hex}  # fmt: skip
    assert desk.table.get(2).nonce == NONCE and desk.log.refused == 1  # type: ignore[union-attr]


def test_a_takeover_signed_by_the_live_session_begins_a_new_one() -> None:
    desk, me = _Desk(), KeyPair()
    desk.admissions.join(1, _join(1, me))
    old = desk.table.get(1)
    assert old is not None
    body = encode({"robot": 1, "nonce": "00000000000000b0", "dh": me.public_hex, "previous": NONCE})
    desk.admissions.join(1, robot_frame(old.key, KEYS.robot(1, "join"), body))
    assert desk.table.get(1).nonce == "00000000000000b0"  # type: ignore[union-attr]
    assert desk.out.getvalue().splitlines()[-1] == "robot 1 (bot1) joined again"


def test_malformed_joins_are_refused_with_the_reason() -> None:
    desk, me = _Desk(), KeyPair()
    desk.admissions.join(1, b"\0" * 32 + encode({"robot": 2, "nonce": NONCE, "dh": me.public_hex}))
    desk.admissions.join(1, b"\0" * 5000)
    desk.admissions.join(1, b"\0" * 32 + encode({"robot": 1, "nonce": NONCE, "dh": "12"}))
    assert desk.out.getvalue().splitlines() == [
        "refused a join frame for robot 1: a join needs the robot's id and a nonce",
        "refused a join frame for robot 1: a join of 5000 bytes is over the 4096-byte limit",
        "refused a join frame for robot 1: a key exchange needs a 512-digit hex public value",
    ]
    assert desk.table.get(1) is None and desk.sent == []


def test_an_ended_sessions_processor_is_told_why_at_most_twice_a_second() -> None:
    desk, me = _Desk(), KeyPair()
    desk.admissions.join(1, _join(1, me))
    key = desk.table.get(1).key  # type: ignore[union-attr]
    desk.admissions.end(1, "its processor died", 7)
    assert 1 not in desk.attendance.live and desk.attendance.log == [(7, 1, "its processor died")]
    assert not desk.admissions.notify_ended(1, NONCE, lambda k: False)  # not signed with its key
    assert not desk.admissions.notify_ended(1, "00000000000000ff", lambda k: True)  # no such session
    sent = len(desk.sent)
    assert desk.admissions.notify_ended(1, NONCE, lambda k: k == key)
    assert desk.admissions.notify_ended(1, NONCE, lambda k: k == key)  # counted, not told again
    notices = desk.sent[sent:]
    assert [w for w, _ in notices] == [KEYS.robot(1, "notice")] and desk.log.refused == 2
    body = decode(open_supervisor_frame(1, key, *notices[0]))
    assert body == {"robot": 1, "nonce": NONCE, "reason": "marked absent at step 7: its processor died"}

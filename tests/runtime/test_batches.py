"""Post verification alone: real post and batched post frames (runtime/frames.py), real session
keys, checked against a session table without a supervisor."""

from __future__ import annotations

import io
import os

import numpy as np
import pytest

from mrcps.mrc.tags import TagLayout
from mrcps.runtime.admissions import Admissions
from mrcps.runtime.attendance import Attendance
from mrcps.runtime.batches import PostVerifier
from mrcps.runtime.frames import candidate_array, encode_batch_array, encode_post
from mrcps.runtime.gathering import Inbox
from mrcps.runtime.protocol import Keys
from mrcps.runtime.ratelimit import RefusalLog
from mrcps.runtime.session import robot_frame
from mrcps.runtime.sessions import Session, SessionTable
from mrcps.runtime.transport import InProcessBus, InProcessTransport
from mrcps.selection import Candidate

KEYS = Keys("b")
LAYOUT = TagLayout(2, 4)
WHERE = KEYS.key("worker", 1, "post")
STEP = 5


def _own(k: int) -> list[int]:
    """Messages robot ``k`` may write."""
    m = np.arange(1 << LAYOUT.width, dtype=np.uint64)
    return [int(v) for v in m[LAYOUT.writable("robot", k, m)]]


class _Fleet:
    """Two robots with live sessions in worker batch 1, gathering the posts for step 5."""

    def __init__(self) -> None:
        bus = InProcessBus()
        self.out = io.StringIO()
        self.log = RefusalLog(self.out)
        self.table = SessionTable(2)
        self.attendance = Attendance(["bot1", "bot2"], self.log.say)
        self.inbox = Inbox(self.attendance)
        t = InProcessTransport(bus)
        admissions = Admissions(t, KEYS, self.table, self.attendance, self.log, lambda k: {})
        self.admissions = admissions
        self.verifier = PostVerifier(KEYS, LAYOUT, self.table, self.attendance, self.inbox, admissions, self.log)
        self.notices: list[str] = []
        InProcessTransport(bus).subscribe(KEYS.key("robot", "*", "notice"), lambda k, p: self.notices.append(k))
        self.sessions = {k: Session(os.urandom(8).hex(), os.urandom(32), b"", 1) for k in (1, 2)}
        for k, s in self.sessions.items():
            self.table.begin(k, s)
            self.attendance.join(k)
        self.inbox.open(STEP)

    def section(self, k: int, count: int = 2, key: bytes | None = None) -> tuple[int, str, bytes, int, str]:
        s = self.sessions[k]
        return (k, s.nonce, s.key if key is None else key, count, f"r{k}a\nr{k}b")

    def batch(
        self, sections: list[tuple[int, str, bytes, int, str]], step: int = STEP, worker: int = 1, where: str = WHERE
    ) -> bytes:
        cands = [Candidate(_own(k)[i], 0, 1.0, ((k - 1) << 32) | i) for k, _, _, n, _ in sections for i in range(n)]
        return encode_batch_array(
            "b", step, worker, LAYOUT.width, where, sections, candidate_array(cands, LAYOUT.width)
        )


def test_the_usual_batch_is_taken_whole_each_robot_its_slice_of_the_candidates() -> None:
    f = _Fleet()
    f.verifier.batch(WHERE, f.batch([f.section(1), f.section(2, count=3)]))
    assert sorted(f.inbox.posts) == [1, 2] and f.out.getvalue() == ""
    assert f.inbox.posts[2].candidates["m"][:, 0].tolist() == _own(2)[:3]
    assert tuple(f.inbox.posts[1].fired) == ("r1a", "r1b")
    f.inbox.open(STEP + 1)  # the next step's batch verifies under the key kept for the worker
    f.verifier.batch(WHERE, f.batch([f.section(1), f.section(2)], step=STEP + 1))
    assert sorted(f.inbox.posts) == [1, 2]


def test_a_forged_section_is_refused_and_the_others_count() -> None:
    f = _Fleet()
    f.verifier.batch(WHERE, f.batch([f.section(1), f.section(2, key=os.urandom(32))]))
    assert sorted(f.inbox.posts) == [1]
    assert f.out.getvalue() == "refused a post from robot 2: not signed by its live session\n"
    assert f.log.refused == 1


@pytest.mark.parametrize(("step", "word"), [(STEP - 1, "stale"), (STEP + 1, "future")])
def test_sections_for_another_step_are_refused_naming_it(step: int, word: str) -> None:
    f = _Fleet()
    f.verifier.batch(WHERE, f.batch([f.section(1), f.section(2)], step=step))
    assert f.inbox.posts == {}
    assert f.out.getvalue().splitlines() == [
        f"refused a post from robot {k}: {word} step {step} (expected {STEP})" for k in (1, 2)
    ]


def test_a_section_writing_another_robots_segment_is_refused_and_the_others_count() -> None:
    f = _Fleet()
    s1, s2 = f.section(1, count=1), f.section(2, count=1)
    cands = [Candidate(_own(2)[0], 0, 1.0, 0), Candidate(_own(2)[0], 0, 1.0, 1 << 32)]  # robot 1 writes robot 2's
    frame = encode_batch_array("b", STEP, 1, LAYOUT.width, WHERE, [s1, s2], candidate_array(cands, LAYOUT.width))
    f.verifier.batch(WHERE, frame)
    assert sorted(f.inbox.posts) == [2] and f.out.getvalue().startswith("refused a post from robot 1: ")


def test_a_batch_claiming_another_worker_or_on_no_workers_key_is_refused() -> None:
    f = _Fleet()
    f.verifier.batch(WHERE, f.batch([f.section(1)], worker=2))
    f.verifier.batch("mrcps/b/worker/01/post", f.batch([f.section(1)]))
    f.verifier.batch(WHERE, b"not a frame")
    lines = f.out.getvalue().splitlines()
    assert lines[0] == (
        "refused a batched post on 'mrcps/b/worker/1/post': "
        "a batched post on worker 1's key claims to come from worker 2"
    )
    assert lines[1] == "refused a batched post on 'mrcps/b/worker/01/post': unknown worker batch"
    assert lines[2].startswith("refused a batched post on 'mrcps/b/worker/1/post': ") and f.inbox.posts == {}


def test_a_section_of_an_ended_session_tells_its_processor_to_join_again() -> None:
    f = _Fleet()
    old = f.section(2)
    f.admissions.end(2, "its processor died (liveliness lost)", STEP - 1)
    f.verifier.batch(WHERE, f.batch([f.section(1), old]))
    assert sorted(f.inbox.posts) == [1] and f.notices == [KEYS.robot(2, "notice")]
    assert "refused a post from robot 2's ended session: marked absent at step 4" in f.out.getvalue()


def test_a_suspected_robot_that_posts_in_a_later_gather_is_cleared_and_back() -> None:
    f = _Fleet()
    f.sessions[1].suspected(f.inbox.round)
    f.attendance.mark_absent(1, "stalled", STEP - 1)
    f.inbox.open(STEP)  # the next gather
    f.verifier.batch(WHERE, f.batch([f.section(1), f.section(2)]))
    assert sorted(f.inbox.posts) == [1, 2] and f.sessions[1].suspect is None and 1 in f.attendance.live
    assert f.out.getvalue().splitlines()[-1] == f"robot 1 is back at step {STEP}"


def _post(f: _Fleet, k: int, step: int = STEP, key: bytes | None = None) -> bytes:
    s = f.sessions[k]
    where = KEYS.robot(k, "post")
    body = encode_post("b", step, k, s.nonce, LAYOUT.width, [Candidate(_own(k)[0], 0, 1.0, (k - 1) << 32)], ["x"])
    return robot_frame(s.key if key is None else key, where, body)


def test_a_robots_own_post_is_taken_when_signed_by_its_session_and_timely() -> None:
    f = _Fleet()
    f.verifier.post(1, _post(f, 1))
    f.verifier.post(2, _post(f, 2, step=STEP - 1))
    f.verifier.post(2, _post(f, 2, key=os.urandom(32)))
    assert sorted(f.inbox.posts) == [1] and tuple(f.inbox.posts[1].fired) == ("x",)
    lines = f.out.getvalue().splitlines()
    assert lines[0] == f"refused a post from robot 2: stale step {STEP - 1} (expected {STEP})"
    assert len(lines) == 2 and lines[1].startswith("refused a post from robot 2: ")

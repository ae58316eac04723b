"""Who is live, the absence log, the inbox of a gather and replayed absences, alone."""

from __future__ import annotations

from pathlib import Path

import pytest

from mrcps.errors import ConfigError
from mrcps.runtime.attendance import Absence, Attendance
from mrcps.runtime.gathering import Inbox, read_absences
from mrcps.runtime.sessions import Session


def _attendance(log: list[tuple[int, int, str]] | None = None) -> tuple[Attendance, list[str]]:
    lines: list[str] = []
    a = Attendance(["bot1", "bot2", "bot3"], lines.append, log or [])
    for k in (1, 2, 3):
        a.join(k)
    return a, lines


def test_a_live_robot_marked_absent_is_logged_once_with_the_step_of_its_list() -> None:
    a, lines = _attendance()
    a.mark_absent(2, "stalled: no post for step 4 within 2 s", 3)
    a.mark_absent(2, "stalled: no post for step 5 within 2 s", 4)  # already absent: the reason only
    assert a.live == {1, 3} and a.log == [Absence(3, 2, "stalled: no post for step 4 within 2 s")]
    assert a.reason(2) == "stalled: no post for step 5 within 2 s" and a.reason(1) == "absent"
    assert lines == [
        "robot 2 (bot2) marked absent at step 3: stalled: no post for step 4 within 2 s; "
        "its segment stays empty and its robot halts"
    ]


def test_an_ended_session_of_an_absent_robot_is_said_but_not_logged_again() -> None:
    a, lines = _attendance()
    a.mark_absent(1, "stalled", 2)
    a.session_ended(1, "its processor died (liveliness lost)", 3)
    a.session_ended(3, "its processor died (liveliness lost)", 3)
    assert [robot for _, robot, _ in a.log] == [1, 3] and a.reason(1) == "its processor died (liveliness lost)"
    assert lines[1] == "robot 1 (bot1): its session ended at step 3: its processor died (liveliness lost)"
    assert lines[2].startswith("robot 3 (bot3) marked absent at step 3: its processor died")


def test_a_robot_back_is_live_again_and_said_once() -> None:
    a, lines = _attendance()
    a.mark_absent(3, "stalled", 1)
    a.back(3, 2)
    a.back(3, 3)
    assert 3 in a.live and lines[-1] == "robot 3 is back at step 2" and len(lines) == 2


def test_a_replayed_absence_is_logged_when_it_begins_and_once() -> None:
    a, lines = _attendance([(0, 2, "stalled")])
    a.replayed(2, "stalled", 0, 1, before=[])  # the resumed run's log has it already
    a.replayed(1, "gone", 4, 5, before=[])
    a.replayed(1, "gone", 5, 6, before=[1])  # it goes on from the step before
    assert a.log == [(0, 2, "stalled"), (4, 1, "gone")] and a.reason(1) == "gone"
    assert lines == ["robot 1 (bot1) absent at step 5 (replayed): gone"]


def test_the_inbox_takes_posts_for_one_gather_at_a_time() -> None:
    a, lines = _attendance()
    inbox, session = Inbox(a), Session("n", b"k", b"w", 1)
    inbox.open(7)
    session.suspected(inbox.round)
    a.mark_absent(1, "stalled", 6)
    inbox.open(8)
    posting = object()
    inbox.accept(1, session, posting)  # type: ignore[arg-type]
    assert inbox.expected == 8 and list(inbox.posts) == [1] and inbox.posts[1] is posting
    assert session.suspect is None and 1 in a.live
    assert lines[-1] == "robot 1 is back at step 8"
    inbox.open(9)
    assert inbox.posts == {} and inbox.round == 3


def _trace(tmp_path: Path, *lines: str) -> Path:
    path = tmp_path / "t.jsonl"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_a_traces_absences_are_read_by_step_and_robot(tmp_path: Path) -> None:
    path = _trace(
        tmp_path,
        '{"header": true}',
        '{"step": 1}',
        "",
        '{"step": 2, "absent": [{"robot": 3, "reason": "stalled"}, {"robot": 1, "reason": "' + "x" * 400 + '"}]}',
    )
    assert read_absences(path, 3) == {2: {3: "stalled", 1: "x" * 300}}


@pytest.mark.parametrize(
    ("line", "says"),
    [
        ("not json", "not a trace line"),
        ('{"absent": [{"robot": 1, "reason": "r"}]}', "needs a step >= 1"),
        ('{"step": 2, "absent": {"robot": 1}}', "needs a step >= 1 and a list of absences"),
        ('{"step": 2, "absent": [{"robot": 4, "reason": "r"}]}', "a robot in 1..3 and a reason"),
        ('{"step": 2, "absent": [{"robot": 1}]}', "a robot in 1..3 and a reason"),
    ],
)
def test_a_line_that_is_not_a_trace_line_is_refused_naming_it(tmp_path: Path, line: str, says: str) -> None:
    path = _trace(tmp_path, '{"step": 1}', line)
    with pytest.raises(ConfigError, match=says) as exc:
        read_absences(path, 3)
    assert f"{path}:2:" in str(exc.value)

"""Gathering a step's posts: the inbox, the absences it leaves, replayed absences, the gathering world.

Before the world posts into list ``t`` the supervisor gathers each live robot processor's post
for step ``t`` (answering list ``t - 1``) until all are in or the step timeout passes, sending the
list again at each quarter of the timeout; a processor whose liveliness token went away and that
posted nothing has its session ended, one that stalled is marked absent (its segment stays empty,
its robot halts). A replayed trace's absences are made again at the same steps.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path
from typing import Protocol

from mrcps.errors import ConfigError
from mrcps.files import read_lines
from mrcps.mrc.system import MRCStepRecord
from mrcps.runtime.admissions import Admissions
from mrcps.runtime.attendance import Attendance
from mrcps.runtime.postings import RobotPosting, merge_postings
from mrcps.runtime.protocol import FrameError, decode
from mrcps.runtime.sessions import Session, SessionTable
from mrcps.sim.simulation import Simulation
from mrcps.trace import ListMade, StepRecord
from mrcps.world import Posting

__all__ = ["RESEND_EVERY", "Gathering", "GatheringWorld", "Inbox", "Supervising", "read_absences"]

RESEND_EVERY = 1.0
"""Seconds at most between two sends of a list whose posts have not all come (a long ``--step-timeout``
would otherwise leave a lost list unanswered for a quarter of it)."""


class Supervising(Protocol):
    """What gathering asks of the supervisor that composes it."""

    @property
    def step(self) -> int:
        """The step of the current list."""
        ...

    @property
    def published(self) -> int:
        """The step whose list went out last."""
        ...

    def publish_list(self) -> None:
        """Send the current list out (whole, and routed to each worker batch)."""
        ...

    def made(self, step: int) -> None:
        """Take the list the system made for ``step`` as the current one."""
        ...

    def gather(self, step: int) -> list[RobotPosting | None]:
        """Each robot's post for ``step`` (``None``: absent)."""
        ...

    def drain(self, timeout: float) -> None:
        """Handle the next event, waiting at most ``timeout`` seconds for it."""
        ...

    def drain_arrived(self) -> None:
        """Handle every event that already arrived."""
        ...


class Inbox:
    """The posts accepted for the step being gathered.

    Args:
        attendance: who is live (a robot that posts is, again).
    """

    def __init__(self, attendance: Attendance) -> None:
        self.attendance = attendance
        self.expected = 0  # the step the posts must be for
        self.round = 0  # how many gathers began (a session's suspicion is dated by it)
        self.posts: dict[int, RobotPosting] = {}

    def open(self, step: int) -> None:
        """Begin gathering the posts for ``step``."""
        self.round += 1
        self.expected = step
        self.posts = {}

    def accept(self, k: int, session: Session, posting: RobotPosting) -> None:
        """Robot ``k``'s verified post under ``session``: it is alive, and live again if absent."""
        session.cleared(self.round)
        self.attendance.back(k, self.expected)
        self.posts[k] = posting

    def accept_all(self, robots: list[int], postings: list[RobotPosting]) -> None:
        """Verified posts of live robots above suspicion (:meth:`accept` would change nothing else)."""
        self.posts.update(zip(robots, postings, strict=True))


class Gathering:
    """Gathers the live processors' posts for a step, and marks who is absent and why.

    Args:
        supervisor: the composer (it handles the events and sends the list again).
        inbox: where verified posts go.
        table: the session table.
        admissions: ends the sessions of processors that died.
        attendance: who is live.
        step_timeout: seconds to wait for the posts of one step.
        replay: absences to make again: step -> {robot: reason} (:func:`read_absences`).
    """

    def __init__(
        self,
        supervisor: Supervising,
        inbox: Inbox,
        table: SessionTable,
        admissions: Admissions,
        attendance: Attendance,
        step_timeout: float,
        replay: dict[int, dict[int, str]],
    ) -> None:
        self.supervisor, self.inbox, self.table, self.admissions = supervisor, inbox, table, admissions
        self.attendance, self.step_timeout, self.replay = attendance, step_timeout, replay

    def gather(self, step: int) -> list[RobotPosting | None]:
        """Each robot's post for ``step``, robot 1 first (``None``: absent)."""
        sup, inbox, live = self.supervisor, self.inbox, self.attendance.live
        inbox.open(step)
        start = time.monotonic()
        deadline = start + self.step_timeout
        every = min(self.step_timeout / 4, RESEND_EVERY)
        resend = start + every
        while not live <= set(inbox.posts) and time.monotonic() < deadline:
            if time.monotonic() >= resend:
                # again, at each quarter of the timeout (at most RESEND_EVERY apart), for a worker
                # whose list or post was lost (Zenoh drops frames under congestion, and a list put
                # as a subscriber is being declared can miss it; answering a list again is idempotent)
                sup.publish_list()
                resend += every
            sup.drain(min(deadline, resend) - time.monotonic())
        sup.drain_arrived()  # handle what already arrived (deaths, late joins)
        listed, posts = sup.step, inbox.posts
        for k in sorted(k for k, s in self.table.live.items() if s.suspect is not None and k not in posts):
            self.admissions.end(k, "its processor died (liveliness lost)", listed)
        for k in sorted(live - set(posts)):
            self.attendance.mark_absent(k, f"stalled: no post for step {step} within {self.step_timeout:g} s", listed)
        postings = [posts.get(k) if k in live else None for k in range(1, self.table.robots + 1)]
        before = self.replay.get(step - 1, {})
        for k, why in sorted(self.replay.get(step, {}).items()):  # the recorded run's absences, again
            postings[k - 1] = None
            self.attendance.replayed(k, why, listed, step, before)
        return postings


class GatheringWorld:
    """The simulation as the run's outside world, with the robot processors' posts gathered first.

    List ``t - 1`` goes out as soon as it is made (before its commands are interpreted and the
    world moves: the processors match it meanwhile, and the next camera images are made
    meanwhile too); before the world posts into list ``t`` the supervisor gathers the
    processors' posts and halts the robots that are absent (so the world's motion detector
    already sees them halted); the step then merges the gathered posts.

    Args:
        supervisor: the composer.
        sim: the simulation.
        last: the run's last step (its list is not matched).
    """

    def __init__(self, supervisor: Supervising, sim: Simulation, last: int) -> None:
        self.supervisor = supervisor
        self.sim = sim
        self.last = last  # the run's last step: its list is not matched
        self._postings: list[RobotPosting | None] = []

    @property
    def postings(self) -> list[RobotPosting | None]:
        """The posts the last step merged, robot 1 first (``None``: absent)."""
        return self._postings

    def post(self, step: int) -> Posting:
        if step > 0:
            sup, mrc = self.supervisor, self.sim.mrc
            if sup.published != step - 1:  # the first step (or the first after a resume)
                sup.publish_list()
            self._postings = sup.gather(step)
            for k, p in enumerate(self._postings, 1):
                if p is None:
                    robot = mrc.robots[k - 1]
                    robot.state = replace(robot.state, motion=None)
        return self.sim.post(step)

    def read(self, record: StepRecord) -> None:
        self.sim.read(record)
        if record.step < self.last:
            # the next list's camera images now, while the processors still match: they depend on
            # the bodies and headings alone, which gathering does not change (halting an absent
            # robot clears its motion only), and the simulation keeps them until the world moves
            self.sim.camera()

    def has_more(self, step: int) -> bool:
        return self.sim.has_more(step)

    def step(self, external: Posting) -> MRCStepRecord:
        """One step made by the robot processors: merge the posts gathered for it, and publish the
        new list as soon as it is made, so the processors match it while the supervisor
        interprets its commands and the world moves (the list depends on neither: :meth:`read`
        follows)."""
        candidates, fired = merge_postings(self._postings, self.sim.mrc.width)
        return self.sim.mrc.step_with(external, candidates, fired, made=self._made)

    def _made(self, new: ListMade) -> None:
        """The new list is made (its commands are not yet interpreted): send it out."""
        self.supervisor.made(new.step)
        if new.step < self.last:
            self.supervisor.publish_list()


def read_absences(path: Path, robots: int) -> dict[int, dict[int, str]]:
    """The absences a trace records: step -> {robot: reason}.

    Raises:
        ConfigError: unreadable, or a line that is not a trace line (naming the line).
    """
    out: dict[int, dict[int, str]] = {}
    for n, text in read_lines(path, "trace to replay", option="--replay-absences"):
        if not text.strip():
            continue
        try:
            line = decode(text.encode("utf-8"))
        except FrameError as exc:
            raise ConfigError(f"{path}:{n}: not a trace line ({exc})") from None
        step, absent = line.get("step"), line.get("absent", [])
        if not isinstance(absent, list) or (absent and (type(step) is not int or step < 1)):
            raise ConfigError(f"{path}:{n}: a trace line needs a step >= 1 and a list of absences")
        for a in absent:
            robot = a.get("robot") if isinstance(a, dict) else None
            reason = a.get("reason") if isinstance(a, dict) else None
            if type(robot) is not int or not 1 <= robot <= robots or not isinstance(reason, str):
                raise ConfigError(f"{path}:{n}: an absence needs a robot in 1..{robots} and a reason")
            assert type(step) is int  # checked above: a line with absences has a step
            out.setdefault(step, {})[robot] = reason[:300]
    return out

"""The system supervisor (the paper's VAX 11/780): the message list, the world, the robots' bodies.

Synchronous steps: publish list ``t`` (as soon as it is made, before its commands are
interpreted: the processors match it while the supervisor interprets and moves the world);
gather each live robot processor's post for step ``t + 1`` (or time out); merge them with
capacity selection exactly as the in-process system does
(:meth:`mrcps.mrc.system.MRCSystem.step_with`); run the commands and the world; publish each
robot's effector commands (channel 2); checkpoint; go on.

Faults: a processor that dies (its liveliness token disappears) or stalls past the step
timeout is marked absent; its segment stays empty and its robot halts; the others go on; it
may join again. Each event is one line on stderr naming the robot. Frames are validated
(:func:`mrcps.runtime.frames.parse_post`); refused ones are logged and never reach the list.

The supervisor composes parts that each own their state: the event queue
(:mod:`~mrcps.runtime.events`), the rate-limited log (:mod:`~mrcps.runtime.ratelimit`), the
session table and the join protocol (:mod:`~mrcps.runtime.sessions`,
:mod:`~mrcps.runtime.admissions`), who is live (:mod:`~mrcps.runtime.attendance`), post
verification (:mod:`~mrcps.runtime.batches`), gathering (:mod:`~mrcps.runtime.gathering`) and
routing (:mod:`~mrcps.runtime.routes`); it runs the steps, publishes the lists and commands and
writes the checkpoints.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
import uuid
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, TextIO

from mrcps.errors import ConfigError
from mrcps.message_list import ints_to_rows, rows_to_ints
from mrcps.mrc.system import MRCStepRecord
from mrcps.runtime.admissions import JOIN_BURST, JOIN_RATE, SIGNED_REFUSALS_PER_SECOND, Admissions
from mrcps.runtime.attendance import Attendance
from mrcps.runtime.batches import PostVerifier
from mrcps.runtime.checkpoint import CheckpointError, CheckpointKey, read_checkpoint, write_checkpoint
from mrcps.runtime.events import MAX_QUEUED_BYTES, MAX_QUEUED_EVENTS, Event, EventQueue
from mrcps.runtime.frames import encode_list, encode_route
from mrcps.runtime.gathering import Gathering, GatheringWorld, Inbox, read_absences
from mrcps.runtime.postings import RobotPosting
from mrcps.runtime.programs import ProgramFiles, program_files
from mrcps.runtime.protocol import MAX_FRAME, Keys, encode, short
from mrcps.runtime.ratelimit import Budget, RefusalLog
from mrcps.runtime.routes import Routes
from mrcps.runtime.session import KeyPair, supervisor_frame
from mrcps.runtime.sessions import Session, SessionTable
from mrcps.runtime.transport import Transport
from mrcps.sim.scenario import Scenario
from mrcps.sim.simulation import Simulation

__all__ = [
    "JOIN_BURST",
    "MAX_QUEUED_BYTES",
    "MAX_QUEUED_EVENTS",
    "SIGNED_REFUSALS_PER_SECOND",
    "Supervisor",
    "read_absences",
]

END_LINGER = 5.0
"""Seconds, at most, the end of a run is sent again for processors that have not yet withdrawn
their liveliness tokens (each withdraws it when it sees the end)."""


class Supervisor:
    """Runs a scenario with remote robot processors.

    Args:
        scenario: the scenario.
        transport: the supervisor's connection.
        keys: the system's keys.
        seed: overrides the scenario's seed.
        step_timeout: seconds to wait for the posts of one step.
        log: where events go.
        checkpoint: a file written after every step, once its record has been handed on
            (:mod:`mrcps.runtime.checkpoint`), signed with a key derived from ``key`` (without
            one: with the key file beside it, ``PATH.key``, created mode 0600 when missing).
        resume: a checkpoint to continue from (its seed and absences too), signed with ``key``'s
            derived key (without one: with the key file beside it).
        trace: where each step's trace line is written and flushed, before its checkpoint.
        key: a long-term key pair, for robots that pin its public value (``--supervisor-key``);
            by default a fresh one per join.
        checkpoint_every: write the checkpoint every this many steps (and at the last one).
        replay: a trace (JSON lines) whose absences are replayed: at each of its steps the robots
            it lists as absent are absent again, with the same reason, whatever their processors
            post (with ``resume``, the resumed run reproduces the first one byte for byte).
    """

    def __init__(
        self,
        scenario: Scenario,
        transport: Transport,
        keys: Keys,
        *,
        seed: int | None = None,
        step_timeout: float = 2.0,
        log: TextIO = sys.stderr,
        checkpoint: str | Path | None = None,
        resume: str | Path | None = None,
        trace: TextIO | None = None,
        key: KeyPair | None = None,
        checkpoint_every: int = 1,
        replay: str | Path | None = None,
    ) -> None:
        if not (isinstance(step_timeout, int | float) and math.isfinite(step_timeout) and step_timeout > 0):
            raise ConfigError(f"step timeout must be a finite positive number of seconds, got {step_timeout!r}")
        self.transport, self.keys, self.log, self.trace = transport, keys, log, trace
        if type(checkpoint_every) is not int or checkpoint_every < 1:
            raise ConfigError(f"checkpoint interval must be a positive number of steps, got {checkpoint_every!r}")
        self.checkpoint_every = checkpoint_every
        self.step_timeout = float(step_timeout)
        self.checkpoint = Path(checkpoint) if checkpoint else None
        self.step = 0
        last: list[str] = []
        absent: list[tuple[int, int, str]] = []
        if resume is not None:
            self.sim, self.step, last, absent = read_checkpoint(Path(resume), scenario, supervisor_key=key)
        else:
            self.sim = Simulation(scenario, seed=seed)
        self._checkpoint_key: CheckpointKey | None = None
        if self.checkpoint is not None:  # signed with the long-term key, else a key file beside it
            try:
                self._checkpoint_key = CheckpointKey.of(self.checkpoint, key, create=True)
            except CheckpointError as exc:
                raise CheckpointError(f"--checkpoint {self.checkpoint}: {exc}") from None
        self.scenario = scenario
        self.n = self.sim.n
        self.replay = read_absences(Path(replay), self.n) if replay is not None else {}
        self._programs = ProgramFiles(self.sim.mrc.specs, self.sim.mrc.sets)
        layout = self.sim.layout
        self._last_strings: list[str] | None = last
        self._rows = ints_to_rows([int(m, 2) for m in last], layout.width)
        self.id = uuid.uuid4().hex[:16]
        # the parts, each owning its state
        self._log = RefusalLog(log)
        self._events = EventQueue(Budget(JOIN_BURST, JOIN_RATE), MAX_FRAME)  # joins per robot id (0: the rest)
        self._table = SessionTable(self.n)
        self._attendance = Attendance([spec.name for spec in self.sim.mrc.specs], self._log.say, absent)
        # joins answered, refusals signed with ``key`` at most SIGNED_REFUSALS_PER_SECOND a second
        self._admissions = Admissions(transport, keys, self._table, self._attendance, self._log, self._welcome, key)
        self._inbox = Inbox(self._attendance)
        self._verifier = PostVerifier(
            keys, layout, self._table, self._attendance, self._inbox, self._admissions, self._log
        )
        self._gathering = Gathering(
            self, self._inbox, self._table, self._admissions, self._attendance, self.step_timeout, self.replay
        )
        # routing by segment, computed once from the compiled sets: the tags each robot's program reads
        self._routes = Routes(layout, self.sim.mrc.sets, self._table)
        transport.subscribe(keys.key("robot", "*", "join"), lambda k, p: self._enqueue(Event("join", k, p)))
        transport.subscribe(keys.key("robot", "*", "post"), lambda k, p: self._enqueue(Event("post", k, p)))
        transport.subscribe(keys.key("worker", "*", "post"), lambda k, p: self._enqueue(Event("batch", k, p)))
        transport.watch_liveliness(keys.key("alive", "**"), lambda k, a: self._enqueue(Event("alive", k, a)))
        self._token = transport.declare_token(keys.key("supervisor", self.id))
        self._made_step = -1  # the step whose list is the current one (:meth:`made`)
        self._published = -1  # the step whose list went out last

    @property
    def last(self) -> list[str]:
        """The current list's messages as bit strings."""
        if self._last_strings is None:
            width = self.sim.layout.width
            self._last_strings = [format(v, f"0{width}b") for v in rows_to_ints(self._rows)]
        return self._last_strings

    @property
    def accepted(self) -> dict[int, str]:
        """Each joined robot's session id (its nonce)."""
        return {k: s.nonce for k, s in self.sessions.items()}

    @property
    def sessions(self) -> Mapping[int, Session]:
        """Each robot's live session (robot -> session)."""
        return self._table.live

    @property
    def live(self) -> set[int]:
        """The robots whose processors post (the others are absent)."""
        return self._attendance.live

    @property
    def absent_log(self) -> list[tuple[int, int, str]]:
        """The absences so far: ``(step, robot, reason)``, the step of the list each was noticed at."""
        return self._attendance.log

    @property
    def refused_frames(self) -> int:
        """Frames refused so far."""
        return self._log.refused

    @property
    def dropped_events(self) -> int:
        """Events dropped before they were queued (past a bound, or joins past their key's rate)."""
        return self._events.dropped

    @property
    def published(self) -> int:
        """The step whose list went out last."""
        return self._published

    @property
    def _queued_bytes(self) -> int:  # what the tests of the queue's bound read
        return self._events.queued_bytes

    # --- events -----------------------------------------------------------------------------

    def _enqueue(self, event: Event) -> None:
        """Queue an event from a transport thread (a join spends a token of its key's budget)."""
        source = (self.keys.robot_of(event.key, "robot", self.n) or 0) if event.kind == "join" else None
        self._events.put(event, source)

    def _handle(self, event: Event) -> None:
        kind, key, data = event
        if kind == "batch":
            self._verifier.batch(key, data)
            return
        if kind == "alive":
            k = self.keys.robot_of(key, "alive", self.n)
            session = self._table.get(k) if k is not None else None
            # only the withdrawal of the live session's own token counts, and only as a suspicion:
            # the session ends if no signed post follows (a forged withdrawal changes nothing)
            if session is not None and not data and key.rsplit("/", 1)[1] == session.nonce:
                session.suspected(self._inbox.round)
            return
        k = self.keys.robot_of(key, "robot", self.n)
        if k is None:
            self._log.refuse(
                f"refused a {kind} frame on {short(key)}: unknown robot id (the system has robots 1..{self.n})"
            )
        elif kind == "join":
            self._admissions.join(k, data)
        else:
            self._verifier.post(k, data)

    def drain(self, timeout: float) -> None:
        """Handle the next event, waiting at most ``timeout`` seconds for it."""
        event = self._events.get(timeout)
        if event is not None:
            self._handle(event)

    _drain = drain

    def drain_arrived(self) -> None:
        """Handle every event that already arrived."""
        while not self._events.empty():
            self.drain(0)

    def _welcome(self, k: int) -> dict[str, Any]:
        """A welcome's fields for robot ``k`` beyond its session's (the programs read again)."""
        return {
            "supervisor": self.id,
            "name": self.sim.mrc.specs[k - 1].name,
            "robots": self.n,
            "payload": self.sim.layout.payload,
            "programs": self._programs.texts(k),
            "policy": self.sim.mrc.policy,
            "bid": dataclasses.asdict(self.sim.mrc.bid_params),
            "step_timeout": self.step_timeout,
        }

    # --- running -----------------------------------------------------------------------------

    def wait_for_robots(self, timeout: float = 30.0) -> None:
        """Wait until every robot of the scenario has joined.

        Raises:
            ConfigError: some did not join within ``timeout`` seconds.
        """
        deadline = time.monotonic() + timeout
        while len(self.live) < self.n and time.monotonic() < deadline:
            self.drain(deadline - time.monotonic())
        self.drain_arrived()
        missing = sorted(set(range(1, self.n + 1)) - self.live)
        if missing:
            raise ConfigError(f"robots {', '.join(map(str, missing))} did not join within {timeout:g} s")

    def gather(self, step: int) -> list[RobotPosting | None]:
        """Each robot's post for ``step``, robot 1 first (``None``: absent): :class:`Gathering`."""
        return self._gathering.gather(step)

    def run(self, steps: int) -> Iterator[MRCStepRecord]:
        """Run to step ``steps``, yielding every step's record (after a resume, from the next step).

        The steps go through the one run loop (:meth:`mrcps.system.ProductionSystem.run`) with the
        simulation as the outside world; only making a step differs: the robot processors match.
        """
        sim, mrc = self.sim, self.sim.mrc
        resume = bool(self.last) or self.step > 0
        world = GatheringWorld(self, sim, steps)
        for record in mrc.run((), world, max_steps=steps, step=world.step, resume=resume):
            assert isinstance(record, MRCStepRecord)
            self.made(record.step)
            if record.step > 0 and record.acted:
                self._send_commands(record)
            if self.trace is not None:  # the trace line is out before the checkpoint that follows it
                self.trace.write(json.dumps(self.trace_line(record, world)) + "\n")
                self.trace.flush()
            if record.step % self.checkpoint_every == 0 or record.step == steps:
                self._save()
            yield record
        self._announce_end(encode({"step": self.step, "metrics": sim.metrics_json()}))

    def _announce_end(self, body: bytes, linger: float = END_LINGER) -> None:
        """Send the end of the run until every live session's processor has withdrawn its
        liveliness token (a processor withdraws it when it sees the end), at most ``linger``
        seconds: Zenoh drops frames under congestion, and a processor that missed the end would
        take the supervisor's exit for its death and join again. A processor between sessions
        gets it too (it is signed for the ended sessions as well). Only liveliness changes are
        handled meanwhile: the posts answering the last list, and joins, are dropped."""
        end = supervisor_frame(self._table.signed_keys(), self.keys.end, body)
        deadline = time.monotonic() + linger
        sessions = self._table.live
        while True:
            self.transport.put(self.keys.end, end)
            resend = min(deadline, time.monotonic() + 0.25)
            while time.monotonic() < resend and any(s.suspect is None for s in sessions.values()):
                event = self._events.get(resend - time.monotonic())
                if event is None:
                    break
                if event.kind == "alive":
                    self._handle(event)
            if time.monotonic() >= deadline or all(s.suspect is not None for s in sessions.values()):
                return

    def made(self, step: int) -> None:
        """Take the list the system made for ``step`` as the current one (once)."""
        if self._made_step == step:
            return
        self.step = step
        self._rows = self.sim.mrc.list_rows()  # the new list as engine rows
        self._last_strings = None
        self._made_step = step

    def trace_line(self, record: MRCStepRecord, world: GatheringWorld | None = None) -> dict[str, Any]:
        """The simulation's trace line of ``record``, with ``"absent"`` (robot, reason) for the robots
        whose processors posted nothing for it (a line without absences is the in-process run's)."""
        line = self.sim.trace_line(record)
        postings = world.postings if world is not None and record.step > 0 else []
        missing = [k for k, p in enumerate(postings, 1) if p is None]
        if missing:
            line["absent"] = [{"robot": k, "reason": self._attendance.reason(k)} for k in missing]
        return line

    def close(self) -> None:
        """Withdraw the supervisor's liveliness token."""
        self._token.undeclare()

    def _send_commands(self, record: MRCStepRecord) -> None:
        """Channel 2: one frame per worker batch (``cmd/<b>``) with the commands of its robots that acted."""
        sessions = self._table.live
        for route in self._routes.routes():
            where = self.keys.key("cmd", route.batch)
            if not self.transport.wanted(where):
                continue  # nobody listens to channel 2 (the robot processors do not need it)
            acted = [(k, record.acted[k]) for k in route.robots if k in record.acted and k in sessions]
            if not acted:
                continue
            body = {
                "step": record.step,
                "robots": {
                    str(k): {
                        "commands": r.commands,
                        "refused": [{"command": o.name, "reason": o.reason} for o in r.outcomes if not o.applied],
                    }
                    for k, r in acted
                },
            }
            keys = {k: sessions[k].key for k, _ in acted}
            self.transport.put(where, supervisor_frame(keys, where, encode(body)))

    def publish_list(self) -> None:
        """The whole list on ``list`` (for observers), and each worker batch's segments on ``route/<b>``."""
        self._published = self.step
        layout, rows = self.sim.layout, self._rows
        width = layout.width
        # always: Zenoh's matching status reaches a new observer's session late (lists would be
        # missed), and a put nobody subscribes to goes nowhere
        body = encode_list(self.keys.system, self.step, width, rows)
        self.transport.put(self.keys.list, supervisor_frame({}, self.keys.list, body))
        tags = layout.tags_of(rows)
        for route in self._routes.routes():
            where = self.keys.key("route", route.batch)
            body = encode_route(self.keys.system, self.step, width, len(rows), rows[route.need[tags]])
            self.transport.put(where, supervisor_frame(route.keys, where, body))

    def _save(self) -> None:
        if self.checkpoint is not None:
            write_checkpoint(
                self.checkpoint,
                sim=self.sim,
                step=self.step,
                messages=self.last,
                absent=self.absent_log,
                key=self._checkpoint_key,
            )


_program_files = program_files  # the name the tests import

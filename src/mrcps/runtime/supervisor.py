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
(:func:`mrcps.runtime.protocol.parse_post`); refused ones are logged and never reach the list.
"""

from __future__ import annotations

import dataclasses
import json
import math
import queue
import sys
import threading
import time
import uuid
from collections import OrderedDict
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from mrcps.errors import ConfigError
from mrcps.files import read_lines
from mrcps.message_list import ints_to_rows, rows_to_ints
from mrcps.mrc.routing import own_tags, reads, tag_count
from mrcps.mrc.system import MRCStepRecord, RobotPosting
from mrcps.rulefile import read_rule_text
from mrcps.runtime.checkpoint import CheckpointError, CheckpointKey, read_checkpoint, write_checkpoint
from mrcps.runtime.frames import (
    HEADER,
    BatchColumns,
    bad_candidates,
    batch_key,
    check_tag,
    decode_batch_columns,
    encode_list,
    encode_route,
    parse_post,
    section_mac,
    validate_candidates,
)
from mrcps.runtime.protocol import MAX_FRAME, FrameError, Keys, canonical_id, decode, encode, short
from mrcps.runtime.session import ROBOT_TAG, KeyPair, open_robot_frame, supervisor_frame
from mrcps.runtime.transport import Transport
from mrcps.sim.scenario import Scenario
from mrcps.sim.simulation import Simulation
from mrcps.trace import StepRecord
from mrcps.world import Posting

__all__ = ["MAX_QUEUED_BYTES", "MAX_QUEUED_EVENTS", "Supervisor", "read_absences"]

MAX_QUEUED_EVENTS = 1 << 16
"""Events (frames, liveliness changes) waiting for the supervisor; past it new ones are dropped."""
MAX_QUEUED_BYTES = 256 << 20
"""Bytes of frames waiting for the supervisor; past it new ones are dropped."""
_LOG_LINES_PER_SECOND = 10
JOIN_BURST = 8
"""Joins one robot's key (``robot/<k>/join``; every other join key shares one) may send at once."""
JOIN_RATE = 4.0
"""Joins a second each key is refilled with (a robot processor sends one every 0.25 s until it is
answered); joins past the burst and the rate are dropped before they are queued, and counted in
``dropped_events``, so a join flood costs the steps a few microseconds a join."""
MAX_JOIN = 4096
"""The largest join frame read, in bytes (a join is about 700)."""
END_LINGER = 5.0
"""Seconds, at most, the end of a run is sent again for processors that have not yet withdrawn
their liveliness tokens (each withdraws it when it sees the end)."""
SIGNED_REFUSALS_PER_SECOND = 10.0
"""Refusals signed with the supervisor's long-term key (one modexp each) answered a second, in all."""


@dataclasses.dataclass
class _Session:
    """A robot processor's accepted session: its public id (the nonce), its key, its welcome."""

    nonce: str
    key: bytes
    welcome: bytes
    batch: int  # the worker batch its routed lists and batched posts go by
    own_program: bool = False  # it runs a program of its own: it gets the whole list
    suspect: int | None = None  # the gather during which its liveliness token went away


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
        self._key = key
        if type(checkpoint_every) is not int or checkpoint_every < 1:
            raise ConfigError(f"checkpoint interval must be a positive number of steps, got {checkpoint_every!r}")
        self.checkpoint_every = checkpoint_every
        self.step_timeout = float(step_timeout)
        self.checkpoint = Path(checkpoint) if checkpoint else None
        self.step = 0
        last: list[str] = []
        self.absent_log: list[tuple[int, int, str]] = []
        if resume is not None:
            self.sim, self.step, last, self.absent_log = read_checkpoint(Path(resume), scenario, supervisor_key=key)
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
        self._programs = [_program_files(spec) for spec in self.sim.mrc.specs]
        for spec, ps in zip(self.sim.mrc.specs, self.sim.mrc.sets, strict=True):
            if spec.controller == "program" and not len(ps):
                path = getattr(spec.program, "path", "?")
                raise ConfigError(
                    f"robot {spec.name}: program {path}: no productions (a production set has one or more)"
                )
        layout = self.sim.layout
        self._last_strings: list[str] | None = last
        self._rows = ints_to_rows([int(m, 2) for m in last], layout.width)
        # routing by segment, computed once from the compiled sets: the tags each robot's program reads
        self._reads = [reads(ps, layout) for ps in self.sim.mrc.sets]
        self._everything = np.ones(tag_count(layout), dtype=np.bool_)
        self._routes: list[tuple[int, list[int], np.ndarray, dict[int, bytes]]] | None = None
        self.sessions: dict[int, _Session] = {}
        self._nonce_of = np.zeros(self.n + 1, dtype=np.uint64)  # each live session's id as a number (0: none)
        # ended sessions: (robot, nonce) -> (key, reason, when last told, batch)
        self._expired: OrderedDict[tuple[int, str], tuple[bytes, str, float, int]] = OrderedDict()
        self.live: set[int] = set()
        self._why: dict[int, str] = {}  # each robot's last reason for being absent
        self.refused_frames = 0
        self.dropped_events = 0
        self._log_window, self._log_count, self._log_suppressed = 0, 0, 0
        self._events: queue.Queue[tuple[str, str, Any]] = queue.Queue(MAX_QUEUED_EVENTS)
        self._queued_bytes = 0
        self._batch_keys: dict[int, tuple[tuple[int, ...], tuple[_Session, ...], bytes]] = {}
        self._bytes_lock = threading.Lock()
        self._joins = _Budget(JOIN_BURST, JOIN_RATE)  # per robot id (0: every other join key)
        self._signed_refusals = _Budget(SIGNED_REFUSALS_PER_SECOND, SIGNED_REFUSALS_PER_SECOND)
        self._gathering = 0
        self.id = uuid.uuid4().hex[:16]
        transport.subscribe(keys.key("robot", "*", "join"), lambda k, p: self._enqueue("join", k, p))
        transport.subscribe(keys.key("robot", "*", "post"), lambda k, p: self._enqueue("post", k, p))
        transport.subscribe(keys.key("worker", "*", "post"), lambda k, p: self._enqueue("batch", k, p))
        transport.watch_liveliness(keys.key("alive", "**"), lambda k, a: self._enqueue("alive", k, a))
        self._token = transport.declare_token(keys.key("supervisor", self.id))
        self._pending_posts: dict[int, RobotPosting] = {}
        self._expected = 0
        self._made_step = -1  # the step whose list is the current one (:meth:`_made`)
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

    # --- events -----------------------------------------------------------------------------

    def _say(self, text: str) -> None:
        print(text, file=self.log, flush=True)

    def _refuse(self, text: str) -> None:
        """Count a refused frame and log it, at most a few lines a second (the rest are counted)."""
        self.refused_frames += 1
        now = int(time.monotonic())
        if now != self._log_window:
            if self._log_suppressed:
                self._say(f"... {self._log_suppressed} more refusals not shown")
            self._log_window, self._log_count, self._log_suppressed = now, 0, 0
        if self._log_count < _LOG_LINES_PER_SECOND:
            self._log_count += 1
            self._say(text[:300])
        else:
            self._log_suppressed += 1

    def _enqueue(self, kind: str, key: str, data: Any) -> None:
        """Queue an event from a transport thread, within the count and byte bounds."""
        size = len(data) if isinstance(data, bytes | bytearray) else 0
        source = (self._robot_of(key, "robot") or 0) if kind == "join" else None
        with self._bytes_lock:
            if source is not None and not self._joins.take(source, time.monotonic()):
                self.dropped_events += 1  # over its key's join rate: never queued
                return
            if size > MAX_FRAME or self._queued_bytes + size > MAX_QUEUED_BYTES:
                self.dropped_events += 1
                return
            self._queued_bytes += size
        try:
            self._events.put_nowait((kind, key, data))
        except queue.Full:
            with self._bytes_lock:
                self._queued_bytes -= size
                self.dropped_events += 1

    def _robot_of(self, key: str, what: str) -> int | None:
        """The robot a key ``mrcps/<system>/<what>/<k>/…`` names, if ``k`` is canonical and in range."""
        parts = key.split("/")
        if len(parts) != 5 or parts[2] != what:
            return None
        k = canonical_id(parts[3])
        return k if k is not None and k <= self.n else None

    def _handle(self, kind: str, key: str, data: Any) -> None:
        if isinstance(data, bytes | bytearray):
            with self._bytes_lock:
                self._queued_bytes -= len(data)
        if kind == "batch":
            self._handle_batch(key, data)
            return
        if kind == "alive":
            k = self._robot_of(key, "alive")
            session = self.sessions.get(k) if k is not None else None
            # only the withdrawal of the live session's own token counts, and only as a suspicion:
            # the session ends if no signed post follows (a forged withdrawal changes nothing)
            if session is not None and not data and key.split("/")[4] == session.nonce and session.suspect is None:
                session.suspect = self._gathering
            return
        k = self._robot_of(key, "robot")
        if k is None:
            self._refuse(
                f"refused a {kind} frame on {short(key)}: unknown robot id (the system has robots 1..{self.n})"
            )
        elif kind == "join":
            self._join(k, data)
        else:
            self._post(k, data)

    def _handle_batch(self, key: str, payload: bytes) -> None:
        w = self._robot_of(key.replace("/worker/", "/robot/", 1), "robot") if "/worker/" in key else None
        if w is None:
            self._refuse(f"refused a batched post on {short(key)}: unknown worker batch")
            return
        where = self.keys.key("worker", w, "post")
        try:
            cols = decode_batch_columns(payload, self.keys.system, self.sim.layout.width)
            if cols.worker != w:
                raise FrameError(f"a batched post on worker {w}'s key claims to come from worker {cols.worker}")
        except FrameError as exc:
            self._refuse(f"refused a batched post on {short(key)}: {exc}")
            return
        # the sections' heads checked all at once: robot, live session, step; every candidate too
        robot = cols.robot
        known = (robot >= 1) & (robot <= self.n)
        live = known & (self._nonce_of[np.where(known, robot, 0)] == cols.nonce) & (cols.nonce != 0)
        timely = cols.section_step == self._expected
        start, stop = cols.start, cols.stop
        counts = np.asarray(stop, dtype=np.int64) - np.asarray(start, dtype=np.int64)
        bad = bad_candidates(cols.candidates, np.repeat(robot, counts), self.sim.layout)
        broken = np.zeros(len(robot), dtype=np.bool_)
        if bad.any():
            broken[np.searchsorted(stop, np.flatnonzero(bad), side="right")] = True
        fine = live & timely & ~broken
        prefix = where.encode() + b"\0"
        sessions, cands, accept = self.sessions, cols.candidates, self._accept
        every = cols.all_labels()  # the labels decoded and bounded once for the batch, when they can be
        ks = robot.tolist()
        held = [sessions.get(k) if ok else None for k, ok in zip(ks, fine.tolist(), strict=True)]
        live_held = [s for s in held if s is not None]
        if (
            every is not None
            and len(live_held) == len(held)
            and self.live.issuperset(ks)
            and all(s.suspect is None for s in live_held)
            and self._batch_signed(w, cols, ks, live_held, prefix)
        ):
            # the usual batch: every section fine, from a live robot above suspicion, and signed
            # (its own tag verifies under a key only the holder of all their session keys can
            # make); _accept would take each posting as it is. The candidates stay the frame's
            # structured array, one slice a robot: the merge takes them as columns
            self._pending_posts.update(
                zip(ks, map(RobotPosting, [cands[a:b] for a, b in zip(start, stop, strict=True)], every), strict=True)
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
                    if len(labels) > 1 << 16 or max(map(len, labels), default=0) > 256:
                        raise FrameError("too many or too long fired labels")
                except FrameError as exc:
                    self._refuse(f"refused a post from robot {k}: {exc}")
                    continue
            # the candidates stay the frame's structured array: the merge takes them as columns
            accept(k, session, RobotPosting(cands[a:b_], labels))

    def _batch_signed(
        self, w: int, cols: BatchColumns, robots: list[int], sessions: list[_Session], where: bytes
    ) -> bool:
        """Whether batch ``cols`` carries its own good tag under the key of these robots' sessions
        (:func:`~mrcps.runtime.frames.batch_key`). The key is kept per worker once a batch has
        verified under it, while the worker's robots and sessions stay the same (so frames
        nobody signed cannot crowd the real workers' keys out)."""
        cached = self._batch_keys.get(w)
        if (
            cached is not None
            and cached[0] == tuple(robots)
            and all(a is b for a, b in zip(cached[1], sessions, strict=True))
        ):
            return cols.batch_signed(cached[2], where)
        key = batch_key(robots, [s.key for s in sessions])
        if not cols.batch_signed(key, where):
            return False
        if w in self._batch_keys or len(self._batch_keys) < 4 * self.n + 16:
            self._batch_keys[w] = (tuple(robots), tuple(sessions), key)
        return True

    def _section_refused(self, where: bytes, cols: BatchColumns, i: int, live: bool) -> None:
        """Why section ``i`` of a batch is refused (found again for it alone), said or counted."""
        k, nonce = int(cols.robot[i]), f"{int(cols.nonce[i]):016x}"
        signed, tag = cols.signed(i), cols.tag[i]
        session = self.sessions.get(k) if 1 <= k <= self.n else None
        if session is None or not live or not check_tag(session.key, where, signed, tag):
            if not 1 <= k <= self.n:
                self._refuse(f"refused a post in a batch for robot {k}: unknown robot id (the system has 1..{self.n})")
            elif not self._notify_expired(k, nonce, lambda key: check_tag(key, where, signed, tag)):
                self._refuse(f"refused a post from robot {k}: not signed by its live session")
            return
        try:
            step = int(cols.section_step[i])
            if step != self._expected:
                stale = "stale" if step < self._expected else "future"
                raise FrameError(f"{stale} step {step} (expected {self._expected})")
            validate_candidates(cols.candidates[cols.start[i] : cols.stop[i]], k, self.sim.layout)
            raise FrameError("a candidate breaks a rule of the wire")  # not reached: it raised
        except FrameError as exc:
            self._refuse(f"refused a post from robot {k}: {exc}")

    def _join(self, k: int, payload: bytes) -> None:
        """A join: the cheap checks first (a repeat of the live session's join, a second process
        for a live slot, a takeover that does not prove itself), then, for a free slot or a proven
        takeover only, the key exchange (two 2048-bit modexps)."""
        where = self.keys.robot(k, "join")
        try:
            if len(payload) > MAX_JOIN:
                raise FrameError(f"a join of {len(payload)} bytes is over the {MAX_JOIN}-byte limit")
            obj = decode(payload[ROBOT_TAG:])
            nonce, previous = obj.get("nonce"), obj.get("previous")
            if obj.get("robot") != k or not isinstance(nonce, str) or not 1 <= len(nonce) <= 64:
                raise FrameError("a join needs the robot's id and a nonce")
        except FrameError as exc:
            self._refuse(f"refused a join frame for robot {k}: {exc}")
            return
        current = self.sessions.get(k)
        if current is not None and current.nonce == nonce:  # a repeated join: answer again
            self.transport.put(self.keys.robot(k, "welcome"), current.welcome)
            return
        if current is not None and not (previous == current.nonce and self._proves(current, where, payload)):
            self._refuse(f"refused a second process claiming robot {k}: robot {k} is already live")
            self._answer_refusal(k, nonce, obj.get("dh"), f"robot {k} is already live")
            return
        keypair = self._key or KeyPair()
        try:
            key = keypair.session_key(obj.get("dh"), f"{self.keys.system}/{k}/{nonce}")
        except FrameError as exc:
            self._refuse(f"refused a join frame for robot {k}: {exc}")
            return
        welcome = self._welcome_frame(k, nonce, keypair, key)
        batch = obj.get("batch")
        if type(batch) is not int or not 1 <= batch <= self.n:
            batch = k
        self.sessions[k] = _Session(nonce, key, welcome, batch, obj.get("program") is True)
        self._nonce_of[k] = _nonce_value(nonce)
        self._routes = None
        self.live.add(k)
        again = " again" if current is not None else ""
        self._say(f"robot {k} ({self.sim.mrc.specs[k - 1].name}) joined{again}")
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
            if not self._signed_refusals.take(0, time.monotonic()):
                return
            try:
                keys[k] = self._key.session_key(dh, f"{self.keys.system}/{k}/{nonce}")
            except FrameError:
                return  # no public value to answer to
            refusal["dh"] = self._key.public_hex
        self.transport.put(where, supervisor_frame(keys, where, encode(refusal)))

    @staticmethod
    def _proves(session: _Session, where: str, payload: bytes) -> bool:
        """Whether a join is signed by ``session``'s key (the same processor starting a new session)."""
        try:
            open_robot_frame(session.key, where, payload)
        except FrameError:
            return False
        return True

    def _welcome_frame(self, k: int, nonce: str, keypair: KeyPair, key: bytes) -> bytes:
        spec = self.sim.mrc.specs[k - 1]
        body = {
            "robot": k,
            "nonce": nonce,
            "accepted": True,
            "reason": None,
            "dh": keypair.public_hex,
            "supervisor": self.id,
            "name": spec.name,
            "robots": self.n,
            "payload": self.sim.layout.payload,
            "programs": [read_rule_text(p) for p in self._programs[k - 1]],
            "policy": self.sim.mrc.policy,
            "bid": dataclasses.asdict(self.sim.mrc.bid_params),
            "step_timeout": self.step_timeout,
        }
        return supervisor_frame({k: key}, self.keys.robot(k, "welcome"), encode(body))

    def _post(self, k: int, payload: bytes) -> None:
        where = self.keys.robot(k, "post")
        session = self.sessions.get(k)
        try:
            body = open_robot_frame(session.key if session else None, where, payload)
            posting = parse_post(
                body,
                system=self.keys.system,
                key_robot=k,
                expected_step=self._expected,
                nonce=session.nonce if session else None,
                layout=self.sim.layout,
            )
        except FrameError as exc:
            if not self._notify_expired_post(k, payload):
                self._refuse(f"refused a post from robot {k}: {exc}")
            return
        assert session is not None  # a post opens only under a session's key
        self._accept(k, session, posting)

    def _accept(self, k: int, session: _Session, posting: RobotPosting) -> None:
        if session.suspect is not None and session.suspect < self._gathering:
            session.suspect = None  # it posted after its token went away: alive
        if k not in self.live:
            self.live.add(k)
            self._say(f"robot {k} is back at step {self._expected}")
        self._pending_posts[k] = posting

    def _notify_expired_post(self, k: int, payload: bytes) -> bool:
        body = payload[ROBOT_TAG:]
        if len(body) < HEADER.size:
            return False
        nonce = HEADER.unpack_from(body)[7].hex()

        def signed(key: bytes) -> bool:
            try:
                open_robot_frame(key, self.keys.robot(k, "post"), payload)
            except FrameError:
                return False
            return True

        return self._notify_expired(k, nonce, signed)

    def _notify_expired(self, k: int, nonce: str, signed: Any) -> bool:
        """Tell a processor whose session ended (and who still signs with its key) why, so it rejoins."""
        if (k, nonce) not in self._expired:
            return False
        key, reason, last, batch = self._expired[(k, nonce)]
        if not signed(key):
            return False
        self.refused_frames += 1
        now = time.monotonic()
        if now - last >= 0.5:  # at most twice a second per session
            self._expired[(k, nonce)] = (key, reason, now, batch)
            self._say(f"refused a post from robot {k}'s ended session: {reason}; told it to join again")
            notice = encode({"robot": k, "nonce": nonce, "reason": reason})
            where = self.keys.robot(k, "notice")
            self.transport.put(where, supervisor_frame({k: key}, where, notice))
        return True

    def _end_session(self, k: int, why: str) -> None:
        session = self.sessions.pop(k)
        self._nonce_of[k] = 0
        self._routes = None
        self._expired[(k, session.nonce)] = (
            session.key,
            f"marked absent at step {self.step}: {why}",
            0.0,
            session.batch,
        )
        while len(self._expired) > 4 * self.n + 16:
            self._expired.popitem(last=False)
        if k in self.live:
            self._mark_absent(k, why)
        else:  # already absent (stalled): say that its session is over too
            self._why[k] = why
            self._say(f"robot {k} ({self.sim.mrc.specs[k - 1].name}): its session ended at step {self.step}: {why}")

    def _mark_absent(self, k: int, why: str) -> None:
        self._why[k] = why
        if k in self.live:
            self.live.discard(k)
            self.absent_log.append((self.step, k, why))
            self._say(
                f"robot {k} ({self.sim.mrc.specs[k - 1].name}) marked absent at step {self.step}: {why}; "
                "its segment stays empty and its robot halts"
            )

    def _signed(self, where: str, body: bytes) -> bytes:
        """A frame every joined robot processor can verify, and the last ended session of each free
        slot too (a stalled processor answers with its old key and is told why it is refused)."""
        keys = {k: key for (k, _), (key, _, _, _) in self._expired.items() if k not in self.sessions}
        keys.update({k: s.key for k, s in self.sessions.items()})
        return supervisor_frame(keys, where, body)

    def _drain(self, timeout: float) -> None:
        try:
            kind, key, data = self._events.get(timeout=max(0.0, timeout))
        except queue.Empty:
            return
        self._handle(kind, key, data)

    # --- running -----------------------------------------------------------------------------

    def wait_for_robots(self, timeout: float = 30.0) -> None:
        """Wait until every robot of the scenario has joined.

        Raises:
            ConfigError: some did not join within ``timeout`` seconds.
        """
        deadline = time.monotonic() + timeout
        while len(self.live) < self.n and time.monotonic() < deadline:
            self._drain(deadline - time.monotonic())
        while not self._events.empty():
            self._drain(0)
        missing = sorted(set(range(1, self.n + 1)) - self.live)
        if missing:
            raise ConfigError(f"robots {', '.join(map(str, missing))} did not join within {timeout:g} s")

    def _gather(self, step: int) -> list[RobotPosting | None]:
        self._gathering += 1
        self._expected = step
        self._pending_posts = {}
        start = time.monotonic()
        deadline = start + self.step_timeout
        resend = start + self.step_timeout / 4
        while not self.live <= set(self._pending_posts) and time.monotonic() < deadline:
            if time.monotonic() >= resend:
                # again, at each quarter of the timeout, for a worker whose list or post was lost
                # (Zenoh drops frames under congestion; answering a list again is idempotent)
                self._publish_list()
                resend += self.step_timeout / 4
            self._drain(min(deadline, resend) - time.monotonic())
        while not self._events.empty():  # handle what already arrived (deaths, late joins)
            self._drain(0)
        for k in sorted(k for k, s in self.sessions.items() if s.suspect is not None and k not in self._pending_posts):
            self._end_session(k, "its processor died (liveliness lost)")
        for k in sorted(self.live - set(self._pending_posts)):
            self._mark_absent(k, f"stalled: no post for step {step} within {self.step_timeout:g} s")
        postings = [self._pending_posts.get(k) if k in self.live else None for k in range(1, self.n + 1)]
        before = self.replay.get(step - 1, {})
        for k, why in sorted(self.replay.get(step, {}).items()):  # the recorded run's absences, again
            postings[k - 1] = None
            self._why[k] = why
            if k not in before and (self.step, k, why) not in self.absent_log:
                self.absent_log.append((self.step, k, why))
                self._say(f"robot {k} ({self.sim.mrc.specs[k - 1].name}) absent at step {step} (replayed): {why}")
        return postings

    def run(self, steps: int) -> Iterator[MRCStepRecord]:
        """Run to step ``steps``, yielding every step's record (after a resume, from the next step).

        The steps go through the one run loop (:meth:`mrcps.system.ProductionSystem.run`) with the
        simulation as the outside world; only making a step differs: the robot processors match.
        """
        sim, mrc = self.sim, self.sim.mrc
        resume = bool(self.last) or self.step > 0
        world = _GatheringWorld(self, steps)
        for record in mrc.run((), world, max_steps=steps, step=world.step, resume=resume):
            assert isinstance(record, MRCStepRecord)
            self._made(record)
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
        end = self._signed(self.keys.end, body)
        deadline = time.monotonic() + linger
        while True:
            self.transport.put(self.keys.end, end)
            resend = min(deadline, time.monotonic() + 0.25)
            while time.monotonic() < resend and any(s.suspect is None for s in self.sessions.values()):
                try:
                    kind, key, data = self._events.get(timeout=max(0.0, resend - time.monotonic()))
                except queue.Empty:
                    break
                if kind == "alive":
                    self._handle(kind, key, data)
                elif isinstance(data, bytes | bytearray):
                    with self._bytes_lock:
                        self._queued_bytes -= len(data)
            if time.monotonic() >= deadline or all(s.suspect is not None for s in self.sessions.values()):
                return

    def _made(self, record: MRCStepRecord) -> None:
        """Take the list ``record`` made as the current one (once)."""
        if self._made_step == record.step:
            return
        mrc = self.sim.mrc
        self.step = record.step
        state = mrc._state  # the new list as the engine holds it (rows or sorted ints)
        self._rows = state if isinstance(state, np.ndarray) else ints_to_rows(list(state), mrc.width)
        self._last_strings = None
        self._made_step = record.step

    def trace_line(self, record: MRCStepRecord, world: _GatheringWorld | None = None) -> dict[str, Any]:
        """The simulation's trace line of ``record``, with ``"absent"`` (robot, reason) for the robots
        whose processors posted nothing for it (a line without absences is the in-process run's)."""
        line = self.sim.trace_line(record)
        postings = world._postings if world is not None and record.step > 0 else []
        missing = [k for k, p in enumerate(postings, 1) if p is None]
        if missing:
            line["absent"] = [{"robot": k, "reason": self._why.get(k, "absent")} for k in missing]
        return line

    def close(self) -> None:
        """Withdraw the supervisor's liveliness token."""
        self._token.undeclare()

    def _batches(self) -> list[tuple[int, list[int], np.ndarray, dict[int, bytes]]]:
        """Per worker batch: its robots (live sessions, and free slots whose last session was in it,
        so a stalled processor answers and is told why), the tags their programs read, and the keys
        its frames are signed with (kept until a session begins or ends)."""
        if self._routes is None:
            members: dict[int, list[int]] = {}
            for k, session in self.sessions.items():
                members.setdefault(session.batch, []).append(k)
            ended: dict[int, bytes] = {}
            for (k, _), (key, _, _, batch) in self._expired.items():
                if k not in self.sessions:
                    ended[k] = key  # its last ended session
                    if k not in members.get(batch, ()):
                        members.setdefault(batch, []).append(k)
            routes = []
            for batch, robots in sorted(members.items()):
                need = own_tags(self.sim.layout, robots)
                for k in robots:
                    live = self.sessions.get(k)
                    need |= self._everything if live is not None and live.own_program else self._reads[k - 1]
                keys = {k: self.sessions[k].key if k in self.sessions else ended[k] for k in sorted(robots)}
                routes.append((batch, sorted(robots), need, keys))
            self._routes = routes
        return self._routes

    def _send_commands(self, record: MRCStepRecord) -> None:
        """Channel 2: one frame per worker batch (``cmd/<b>``) with the commands of its robots that acted."""
        for batch, robots, _, _ in self._batches():
            where = self.keys.key("cmd", batch)
            if not self.transport.wanted(where):
                continue  # nobody listens to channel 2 (the robot processors do not need it)
            acted = [(k, record.acted[k - 1]) for k in robots if k - 1 in record.acted and k in self.sessions]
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
            keys = {k: self.sessions[k].key for k, _ in acted}
            self.transport.put(where, supervisor_frame(keys, where, encode(body)))

    def _publish_list(self) -> None:
        """The whole list on ``list`` (for observers), and each worker batch's segments on ``route/<b>``."""
        self._published = self.step
        layout, rows = self.sim.layout, self._rows
        width = layout.width
        # always: Zenoh's matching status reaches a new observer's session late (lists would be
        # missed), and a put nobody subscribes to goes nowhere
        body = encode_list(self.keys.system, self.step, width, rows)
        self.transport.put(self.keys.list, supervisor_frame({}, self.keys.list, body))
        tags = _tags(rows, layout.payload)
        for batch, _, need, keys in self._batches():
            where = self.keys.key("route", batch)
            body = encode_route(self.keys.system, self.step, width, len(rows), rows[need[tags]])
            self.transport.put(where, supervisor_frame(keys, where, body))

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


class _Budget:
    """Token buckets, one per id: each holds up to ``burst`` tokens and gains ``rate`` a second; an
    event spends one or is refused. The caller bounds the ids (robot ids, 0 for the rest).

    Examples:
        >>> b = _Budget(burst=2, rate=1.0)
        >>> [b.take(1, 0.0), b.take(1, 0.0), b.take(1, 0.0), b.take(2, 0.0), b.take(1, 1.0)]
        [True, True, False, True, True]
    """

    def __init__(self, burst: float, rate: float) -> None:
        self.burst, self.rate = float(burst), float(rate)
        self._level: dict[int, tuple[float, float]] = {}  # id -> (tokens, when last counted)

    def take(self, key: int, now: float) -> bool:
        """Spend a token of ``key`` at time ``now`` (seconds), if it has one."""
        tokens, then = self._level.get(key, (self.burst, now))
        tokens = min(self.burst, tokens + max(0.0, now - then) * self.rate)
        ok = tokens >= 1.0
        self._level[key] = (tokens - 1.0 if ok else tokens, now)
        return ok


class _GatheringWorld:
    """The simulation as the run's outside world, with the robot processors' posts gathered first.

    List ``t - 1`` goes out as soon as it is made (before its commands are interpreted and the
    world moves: the processors match it meanwhile, and the next camera images are made
    meanwhile too); before the world posts into list ``t`` the supervisor gathers the
    processors' posts and halts the robots that are absent (so the world's motion detector
    already sees them halted); the step then merges the gathered posts.
    """

    def __init__(self, supervisor: Supervisor, last: int) -> None:
        self.supervisor = supervisor
        self.sim = supervisor.sim
        self.last = last  # the run's last step: its list is not matched
        self._postings: list[RobotPosting | None] = []

    def post(self, step: int) -> Posting:
        if step > 0:
            sup, mrc = self.supervisor, self.sim.mrc
            if sup._published != step - 1:  # the first step (or the first after a resume)
                sup._publish_list()
            self._postings = sup._gather(step)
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
        return self.sim.mrc.step_with(external, self._postings, made=self._made)

    def _made(self, record: MRCStepRecord) -> None:
        """The new list is made (its commands are not yet interpreted): send it out."""
        self.supervisor._made(record)
        if record.step < self.last:
            self.supervisor._publish_list()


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


def _nonce_value(nonce: str) -> int:
    """A session id's value as a batched post's section carries it (0 when it cannot be one)."""
    try:
        return int(nonce, 16) if len(nonce) == 16 else 0  # 16 hex digits: below 2**64
    except ValueError:
        return 0


def _tags(rows: np.ndarray, payload: int) -> np.ndarray:
    """Each message's tag (``m >> payload``), from engine rows (most significant word first)."""
    words = rows.shape[1]
    if payload >= 64 * (words - 1):  # the tag lies in the first word
        tags: np.ndarray = (rows[:, 0] >> np.uint64(payload - 64 * (words - 1))).astype(np.int64)
        return tags
    return np.array([v >> payload for v in rows_to_ints(rows)], dtype=np.int64)


def _program_files(spec: Any) -> list[str]:
    """The files a robot's program was read from (combined programs join their paths with ``+``).

    Raises:
        ConfigError: a part is not a file (a ``+`` in a file name cannot be told from a combination),
            a program not read from a file, or a robot without a program.
    """
    program = getattr(spec, "program", None)
    if getattr(spec, "controller", "program") != "program":
        raise ConfigError(
            f"robot {spec.name} runs the {spec.controller!r} controller: remote robot processors run programs only"
        )
    if program is None or str(program.path).startswith("<"):
        where = "none" if program is None else program.path
        raise ConfigError(
            f"robot {spec.name}: its program was not read from a file ({where}): a robot processor is sent "
            "its program files' text"
        )
    parts = str(program.path).split("+")
    for part in parts:
        if not Path(part).is_file():
            raise ConfigError(
                f"robot {spec.name}: program path {program.path!r}: {part!r} is not a file "
                "(a '+' joins combined programs and cannot appear in a program file's name)"
            )
    return parts

"""A worker process's robot processors: many robots over one Zenoh session, matched as ONE set.

Each hosted robot keeps its own session (its join, Diffie-Hellman key, welcome and rejoins:
:class:`~mrcps.runtime.processor.RobotProcessor`); the worker does the per-step work for all of
them at once. It subscribes once to its batch's routed list (``route/<b>``, ``b`` its lowest
robot id: only the segments its robots' programs read, :mod:`mrcps.mrc.routing`), lets each
robot check its own tag on it, matches the hosted robots' compiled productions as one
:class:`~mrcps.system.ProductionSystem` (the engine's compiled matching, and
:func:`mrcps.selection.candidates` with one candidate per robot and action, exactly what each
robot's processor would post on its own) and publishes one batched post frame
(``worker/<b>/post``) whose section for robot ``k`` is signed with robot ``k``'s session key.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Sequence
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from mrcps.bidding import BidParams
from mrcps.message_list import ints_to_rows
from mrcps.production import ProductionSet
from mrcps.runtime.frames import cand_dtype, decode_route, encode_batch_array
from mrcps.runtime.protocol import FrameError, Keys, short
from mrcps.runtime.session import SignedFrame
from mrcps.runtime.transport import Transport
from mrcps.selection import candidate_arrays
from mrcps.system import ProductionSystem

if TYPE_CHECKING:
    from mrcps.runtime.processor import RobotProcessor

__all__ = ["HostedSet", "Worker"]


class HostedSet(ProductionSystem):
    """The compiled production sets of several robots as one set: each production's group is its
    robot (0-based) and its order ``robot << 32 | index within the robot's set``, as in the
    in-process system's one compiled set (:class:`~mrcps.mrc.system.MRCSystem`).

    Args:
        sets: (robot k, its compiled set) pairs.
        width: the message width.
        policy: the system's (from the welcome).
        bid_params: likewise.
    """

    def __init__(
        self, sets: Sequence[tuple[int, ProductionSet]], width: int, policy: str, bid_params: BidParams
    ) -> None:
        sets = sorted(sets, key=lambda kv: kv[0])  # robot by robot: each robot's productions are one slice
        sizes = [len(ps) for _, ps in sets]
        self.robot_ids = np.array([k for k, _ in sets], dtype=np.int64)
        self._group = np.repeat(self.robot_ids - 1, sizes)
        local = np.concatenate([np.arange(n, dtype=np.int64) for n in sizes]) if sets else np.zeros(0, np.int64)
        prods = tuple(p for _, ps in sets for p in ps.productions)
        super().__init__(ProductionSet(prods, width), policy=policy, group=self._group, local=local)
        self.bid_params = bid_params
        self.hosts = frozenset(int(k) for k in self.robot_ids.tolist())

    def answer_arrays(
        self, rows: np.ndarray, total: int, robots: Sequence[int]
    ) -> tuple[np.ndarray, list[int], list[bytes]]:
        """Per robot of ``robots`` (ascending, hosted here), the candidates its productions post
        on a list holding ``rows`` (all the messages those productions can match) out of
        ``total``, in the batched post's form: every candidate in one structured array
        (:func:`~mrcps.runtime.frames.cand_dtype`, robot by robot, each robot's in order), each
        robot's number of candidates, and each robot's fired labels joined by newlines (UTF-8)."""
        sat = self._satisfied(rows, total)
        arrays = candidate_arrays(
            self.producers, sat, self.policy, strengths=self.strengths, bid_params=self.bid_params, by_group=True
        )
        words = self._action_rows.shape[1]
        out = np.zeros(len(arrays.order), dtype=cand_dtype(words))
        out["m"] = self._action_rows[arrays.action]
        out["p"], out["s"], out["o"] = arrays.priority, arrays.strength, arrays.order
        # candidates come in order (robot << 32 | index): each robot's are one slice
        wanted = np.asarray(robots, dtype=np.int64) - 1
        lo = np.searchsorted(arrays.group, wanted, side="left")
        hi = np.searchsorted(arrays.group, wanted, side="right")
        if len(wanted) != len(self.robot_ids) or not np.array_equal(wanted, self.robot_ids - 1):
            out = out[np.concatenate([np.arange(a, b) for a, b in zip(lo.tolist(), hi.tolist(), strict=True)])]
        return out, (hi - lo).tolist(), self._fired(sat, wanted)

    def _satisfied(self, rows: np.ndarray, total: int) -> list[int]:
        if not len(self.productions):
            return []
        return self.satisfied_by(rows, whole=total)  # "nothing fires on an empty list": the whole list

    def _fired(self, sat: Sequence[int], wanted: np.ndarray) -> list[bytes]:
        """The fired labels of each robot of ``wanted`` (0-based, ascending), joined by newlines
        (satisfied productions come robot by robot)."""
        if not len(sat):
            return [b""] * len(wanted)
        labels = self._label_bytes
        names = [labels[i] for i in sat]
        group = self._group[np.asarray(sat, dtype=np.int64)]
        lo = np.searchsorted(group, wanted, side="left").tolist()
        hi = np.searchsorted(group, wanted, side="right").tolist()
        return [b"\n".join(names[a:b]) for a, b in zip(lo, hi, strict=True)]

    @cached_property
    def _label_bytes(self) -> list[bytes]:
        return [label.encode("utf-8") for label in self.labels]

    @cached_property
    def _action_rows(self) -> np.ndarray:
        """Each distinct action as the wire's words (least significant first; the engine's rows
        are most significant first)."""
        return np.ascontiguousarray(ints_to_rows(list(self.producers.actions), self.productions.width)[:, ::-1])


class Worker:
    """The robot processors of one process, over one transport.

    Args:
        transport: the process's one connection.
        keys: the system's keys.
        robots: the hosted robots' indices (may be empty, then :meth:`attach` them).
        program: as :class:`~mrcps.runtime.processor.RobotProcessor`'s.
        log: likewise.
        supervisor_key: likewise.
        rejoin_timeout: how long each robot of ``robots`` resends its rejoin, in seconds, before it
            gives up (:attr:`~mrcps.runtime.processor.RobotProcessor.rejoin_timeout`).
    """

    def __init__(
        self,
        transport: Transport,
        keys: Keys,
        robots: Sequence[int] = (),
        *,
        program: str | Path | None = None,
        log: TextIO = sys.stderr,
        supervisor_key: str | None = None,
        rejoin_timeout: float = 30.0,
    ) -> None:
        from mrcps.runtime.processor import RobotProcessor

        self.transport, self.keys, self.log = transport, keys, log
        self.procs: dict[int, RobotProcessor] = {}
        self._lock = threading.Lock()
        self._subscribed = False
        self._hosted: HostedSet | None = None
        self._hosted_key: tuple[tuple[int, int], ...] = ()
        self.refused_routes = 0
        self._macs: dict[tuple[bytes, bytes], Any] = {}  # each session's keyed hash for its section tags
        self._last_log = 0.0
        self._rejoin_lock = threading.Lock()
        self._rejoining = False  # a thread resends the rejoining robots' joins
        self.closed = False  # after close(): nothing more is sent (the transport is being closed)
        for k in robots:
            proc = RobotProcessor(
                transport, keys, k, program=program, log=log, supervisor_key=supervisor_key, worker=self
            )
            proc.rejoin_timeout = rejoin_timeout  # (RobotProcessor takes no rejoin_timeout= yet)

    @property
    def batch(self) -> int:
        """The batch this worker's routed lists and posts go by: its lowest robot id."""
        return min(self.procs)

    def attach(self, proc: RobotProcessor) -> None:
        """Host ``proc`` (before it begins)."""
        self.procs[proc.robot] = proc

    def begin(self) -> None:
        """Every hosted robot subscribes, declares its token and sends a join."""
        for p in self.procs.values():
            p.begin()

    def start(self, timeout: float = 30.0) -> None:
        """Join every hosted robot (the joins go out together, then each answer is awaited).

        Raises:
            ConfigError: as :meth:`RobotProcessor.start`.
        """
        self.begin()
        for p in self.procs.values():
            p.await_welcome(timeout)

    @property
    def ended(self) -> bool:
        """Whether the supervisor ended the run for every hosted robot."""
        return all(p.ended.is_set() for p in self.procs.values())

    def subscribe(self) -> None:
        """Subscribe (once) for every hosted robot at once: the batch's routed lists, the welcomes
        and notices (``robot/*/…``, handed to the robot the key names), the end of the run and the
        supervisors' liveliness. The subscriptions, and so the threads Zenoh runs their callbacks
        on, do not grow with the robots hosted (one set per robot was four threads a robot)."""
        if not self._subscribed:
            self._subscribed = True
            t, keys = self.transport, self.keys
            t.subscribe(keys.key("route", self.batch), self._on_route)
            t.subscribe(keys.robot("*", "welcome"), self._on_welcome)
            t.subscribe(keys.robot("*", "notice"), self._on_notice)
            t.subscribe(keys.end, self._on_end)
            t.watch_liveliness(keys.key("supervisor", "*"), self._on_supervisor)

    def close(self) -> None:
        """Stop answering and joining, before the transport closes: a routed list still queued
        (a stopped process continued has many) is then dropped, not answered on a closed session
        (it was a 'session closed' traceback for each)."""
        with self._lock, self._rejoin_lock:
            self.closed = True

    def _hosted_proc(self, key: str) -> RobotProcessor | None:
        """The hosted robot a key ``mrcps/<system>/robot/<k>/…`` names (else ``None``)."""
        k = self.keys.robot_of(key)
        return self.procs.get(k) if k is not None else None

    def _on_welcome(self, key: str, payload: bytes) -> None:
        proc = self._hosted_proc(key)
        if proc is not None:
            proc.on_welcome(key, payload)

    def _on_notice(self, key: str, payload: bytes) -> None:
        proc = self._hosted_proc(key)
        if proc is not None:
            proc.on_notice(key, payload)

    def _on_end(self, key: str, payload: bytes) -> None:
        """The end of the run: every hosted robot whose session (or ended session) it is signed for
        ends; once one good tag shows it is the supervisor's, so do the robots between sessions
        (rejoining: they hold no key it could carry a tag for)."""
        try:
            frame = SignedFrame(key, payload)
        except FrameError:
            return
        signed = [p for p in self.procs.values() if p.signed_end(frame)]
        if not signed:
            return
        for p in self.procs.values():
            if p in signed or p.key is None:
                p.finish()

    def _on_supervisor(self, key: str, alive: bool) -> None:
        """A supervisor's liveliness token went away: one thread (not one a robot) waits for the end
        of the run and otherwise rejoins the robots whose supervisor it was."""
        if alive:
            return
        gone = [
            p
            for p in self.procs.values()
            if p.supervisor is not None and key == self.keys.key("supervisor", p.supervisor)
        ]
        if gone:
            threading.Thread(target=self._supervisor_gone, args=(gone,), daemon=True).start()

    def _supervisor_gone(self, gone: list[RobotProcessor]) -> None:
        # the end of a run can arrive after the token's withdrawal (it may travel through other peers),
        # and a signed list after it shows the supervisor alive (the withdrawal was forged or transient)
        lost_at = time.monotonic()
        supervisors = {p.robot: p.supervisor for p in gone}
        grace = max(p.END_GRACE + 2 * p.step_timeout for p in gone)
        deadline = lost_at + grace
        while time.monotonic() < deadline and not all(p.ended.is_set() for p in gone):
            time.sleep(min(0.05, max(0.0, deadline - time.monotonic())))
        again = [p for p in gone if p.gone_since(lost_at, supervisors[p.robot])]
        if again:
            print(
                f"robots {short(sorted(p.robot for p in again), 200)}: the supervisor is gone; joining again"
                if len(again) > 1
                else f"robot {again[0].robot}: the supervisor is gone; joining again",
                file=self.log,
                flush=True,
            )
            for p in again:
                p.rejoin(replace=True)

    def start_rejoining(self) -> None:
        """Resend the joins of every rejoining robot, from one thread (started if none runs)."""
        with self._rejoin_lock:
            if self._rejoining:
                return
            self._rejoining = True
        threading.Thread(target=self._retry_joins, daemon=True).start()

    def _retry_joins(self) -> None:
        """Every quarter second, the join of each robot still rejoining, until a supervisor answers
        it, the run ends, or its :attr:`~RobotProcessor.rejoin_timeout` runs out (then it is lost)."""
        while True:
            time.sleep(0.25)
            with self._rejoin_lock:
                waiting = [p for p in self.procs.values() if p.rejoin_deadline is not None]
                if not waiting:
                    self._rejoining = False
                    return
            with self._lock:
                if self.closed:
                    return
                for p in waiting:
                    p.retry_join()

    def _say(self, text: str) -> None:
        now = time.monotonic()
        if now - self._last_log >= 1.0:  # at most one line a second: frames may be hostile
            self._last_log = now
            print(text, file=self.log, flush=True)

    def _hosted_set(self, procs: Sequence[RobotProcessor]) -> HostedSet:
        key = tuple((p.robot, id(p.production_set)) for p in procs)
        if self._hosted is None or key != self._hosted_key:
            first = procs[0]
            assert first.layout is not None
            sets = [(p.robot, p.production_set) for p in procs if p.production_set is not None]
            self._hosted = HostedSet(sets, first.layout.width, first.policy, first.bid_params)
            self._hosted_key = key
        return self._hosted

    def _on_route(self, key: str, payload: bytes) -> None:
        with self._lock:
            if self.closed:
                return
            try:
                frame = SignedFrame(key, payload)
            except FrameError:
                self.refused_routes += 1
                return
            # one good tag shows the body is the supervisor's (only it and that robot hold the key):
            # the other robots it names answer without checking their own (one HMAC, not one each)
            ready, authentic = [], False
            for p in self.procs.values():
                if p.ready(frame, authentic):
                    ready.append(p)
                    authentic = True
            if not ready:
                self.refused_routes += 1  # not signed for any of our sessions: never answered, never echoed
                return
            configured = [p for p in self.procs.values() if p.production_set is not None and p.layout is not None]
            layout = ready[0].layout
            assert layout is not None
            try:
                step, total, rows = decode_route(frame.body, self.keys.system, layout.width)
            except FrameError as exc:
                self._say(f"robots {short(sorted(self.procs), 40)}: refused a routed list: {short(exc, 200)}")
                return
            robots = sorted(p.robot for p in ready)
            hosted = self._hosted_set(configured)
            robots = [k for k in robots if k in hosted.hosts]  # a robot not yet configured posts nothing
            # (its section is empty: the array holds the others' candidates in section order)
            cands, counts, fired = hosted.answer_arrays(rows, total, robots)
            where = self.keys.key("worker", self.batch, "post")
            sections = []
            got = dict(zip(robots, zip(counts, fired, strict=True), strict=True))
            for p in sorted(ready, key=lambda p: p.robot):
                assert p.key is not None
                count, labels = got.get(p.robot, (0, b""))
                sections.append((p.robot, p.nonce, p.key, count, labels))
                if p.answered != step:  # a list sent again is answered again, but counted once
                    p.answered, p.steps = step, p.steps + 1
            if len(self._macs) > 4 * len(self.procs) + 16:
                self._macs.clear()  # sessions come and go: the keyed hashes of ended ones are dropped
            post = encode_batch_array(
                self.keys.system, step + 1, self.batch, layout.width, where, sections, cands, self._macs
            )
            self.transport.put(where, post)

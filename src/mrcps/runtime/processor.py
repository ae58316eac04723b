"""A robot processor (the paper's LSI 11/23): its own production set, matched against each list.

It joins the supervisor (``robot/<k>/join``, answered on ``robot/<k>/welcome``) while holding
a liveliness token and keeps its session (key, rejoins, notices). The per-step work, matching
the routed list and posting, is its :class:`~mrcps.runtime.worker.Worker`'s: one per process,
hosting one robot or many (matched as one compiled set, posted as one batched frame).
"""

from __future__ import annotations

import struct
import sys
import threading
import time
import uuid
from pathlib import Path
from typing import Any, TextIO

from mrcps.bidding import BidParams
from mrcps.errors import ConfigError, MrcpsError
from mrcps.mrc.program import RobotProgram, parse_program
from mrcps.mrc.tags import TagLayout
from mrcps.production import ProductionSet
from mrcps.rulefile import read_rule_text
from mrcps.runtime.protocol import FrameError, Keys, decode, encode, short
from mrcps.runtime.session import KeyPair, SignedFrame, open_supervisor_frame, robot_frame
from mrcps.runtime.transport import Transport
from mrcps.runtime.worker import Worker
from mrcps.selection import check_policy

__all__ = ["RobotProcessor"]


class RobotProcessor:
    """One robot processor.

    Args:
        transport: its connection.
        keys: the system's keys.
        robot: its index k.
        program: a program file to run instead of the one the scenario names.
        log: where events go (one line each).
        supervisor_key: the supervisor's pinned public value (``--supervisor-key``): welcomes
            from any other supervisor are ignored.
        worker: the process's worker hosting it (default: a worker of its own).
    """

    def __init__(
        self,
        transport: Transport,
        keys: Keys,
        robot: int,
        *,
        program: str | Path | None = None,
        log: TextIO = sys.stderr,
        supervisor_key: str | None = None,
        worker: Worker | None = None,
    ) -> None:
        self.transport, self.keys, self.robot, self.log = transport, keys, robot, log
        self.worker = worker if worker is not None else Worker(transport, keys, log=log)
        self.worker.attach(self)
        self.nonce = uuid.uuid4().hex[:16]
        self._keypair = KeyPair()
        self.supervisor_key = supervisor_key
        self.key: bytes | None = None  # the session key, from the welcome
        self.supervisor: str | None = None  # the supervisor's liveliness token id, from the welcome
        self._previous: tuple[str, bytes] | None = None  # the session a rejoin replaces
        self._token: Any = None
        self.lost = threading.Event()  # set when the supervisor is gone and none answered a rejoin
        self.rejoin_timeout = 30.0
        self.rejoin_deadline: float | None = None  # while rejoining: when it gives up
        self._ended_key: bytes | None = None  # the session a rejoin left (the run's end may be signed for it)
        self.refused_lists = 0
        self._configuring = False
        self.step_timeout = 2.0  # the supervisor's, from the welcome
        self._last_signed = 0.0  # when the last signed list arrived
        self.own_program = parse_program(read_rule_text(program), path=program) if program else None
        self.production_set: ProductionSet | None = None
        self.layout: TagLayout | None = None
        self.name = f"robot{robot}"
        self.refusal: str | None = None
        self.welcomed = threading.Event()
        self.ended = threading.Event()
        self.steps = 0  # steps answered
        self.answered: int | None = None  # the last list answered
        self._bad_welcomes = 0
        self.policy = "priority"
        self.bid_params = BidParams()

    END_GRACE = 2.0
    """Seconds (plus two step timeouts) to wait for a signed frame after the supervisor's token went away."""

    def start(self, timeout: float = 30.0) -> None:
        """Join the supervisor and start answering lists.

        Raises:
            ConfigError: the supervisor refused the join, or did not answer within ``timeout`` seconds.
        """
        self.begin()
        self.await_welcome(timeout)

    def await_welcome(self, timeout: float = 30.0) -> None:
        """After :meth:`begin`: send the join again until the supervisor answers.

        Raises:
            ConfigError: the supervisor refused the join, or did not answer within ``timeout`` seconds.
        """
        t, k = self.transport, self.robot
        join = self._join_frame()
        waited = 0.0
        while not self.welcomed.wait(0.25):
            waited += 0.25
            if waited >= timeout:
                raise ConfigError(
                    f"robot {k}: no answer from a supervisor of system {self.keys.system!r} within {timeout:g} s"
                )
            t.put(self.keys.robot(k, "join"), join)
        if self.refusal is not None:
            raise ConfigError(f"robot {k}: the supervisor refused to let it join: {self.refusal}")

    def begin(self) -> None:
        """Subscribe, declare the liveliness token and send one join (without waiting for the answer)."""
        t, k = self.transport, self.robot
        self.worker.subscribe()  # the worker's subscriptions serve all its robots (welcome, notice, end, ...)
        self._token = t.declare_token(self.keys.alive(k, self.nonce))
        t.put(self.keys.robot(k, "join"), self._join_frame())

    def _join_frame(self) -> bytes:
        body = {
            "robot": self.robot,
            "nonce": self.nonce,
            "program": self.own_program is not None,
            "dh": self._keypair.public_hex,
            "previous": self._previous[0] if self._previous else None,
            "batch": self.worker.batch,
        }
        # a rejoin is signed with the session it replaces (the proof that it is the same processor)
        key = self._previous[1] if self._previous else b""
        return robot_frame(key, self.keys.robot(self.robot, "join"), encode(body))

    def _open(self, where: str, payload: bytes) -> dict[str, Any] | None:
        """A supervisor-only frame's object, if signed with this session's key (else ``None``)."""
        try:
            return decode(open_supervisor_frame(self.robot, self.key, where, payload))
        except FrameError:
            return None

    def _bad_welcome(self, why: str) -> None:
        """Report a welcome that cannot be read (the first, then every hundredth: frames may be hostile)."""
        self._bad_welcomes += 1
        if self._bad_welcomes == 1 or self._bad_welcomes % 100 == 0:
            print(
                f"robot {self.robot}: refused a bad welcome frame ({self._bad_welcomes} so far): {why}",
                file=self.log,
                flush=True,
            )

    def on_welcome(self, key: str, payload: bytes) -> None:
        """A frame on ``robot/<k>/welcome`` (from the worker): the answer to a join, if it is ours."""
        try:
            (count,) = struct.unpack_from(">I", payload)
            obj = decode(payload[4 + 20 * count :])
        except (FrameError, struct.error) as exc:
            self._bad_welcome(str(exc)[:200] or "too short")
            return
        if obj.get("nonce") != self.nonce or self.welcomed.is_set():
            return
        if self.supervisor_key is not None and obj.get("dh") != self.supervisor_key:
            return  # not the pinned supervisor
        self._configuring = True
        try:
            session_key = self._keypair.session_key(obj.get("dh"), f"{self.keys.system}/{self.robot}/{self.nonce}")
            open_supervisor_frame(self.robot, session_key, key, payload)
        except FrameError as exc:
            if obj.get("accepted") or self.supervisor_key is not None:
                self._configuring = False
                self._bad_welcome(f"not signed by the supervisor that answered this join ({exc})")
                return
        if not obj.get("accepted"):
            reason = str(obj.get("reason", "refused"))[:200]
            self._configuring = False
            if self.rejoin_deadline is not None:  # rejoining: a refusal (maybe forged) is not final
                if reason != self.refusal:
                    print(f"robot {self.robot}: a join was refused ({reason}); trying again", file=self.log, flush=True)
                self.refusal = reason
                return
            self.refusal = reason
            self.welcomed.set()
            return
        try:
            self._configure(obj)
        except (MrcpsError, KeyError, TypeError, ValueError) as exc:
            self.refusal = f"bad welcome: {str(exc)[:200]}"
            self._bad_welcome(self.refusal)
        else:
            self.key, self.supervisor = session_key, str(obj.get("supervisor"))
            if self._previous is not None:
                print(f"robot {self.robot}: joined again", file=self.log, flush=True)
            self._previous, self.rejoin_deadline, self.refusal = None, None, None
        self.welcomed.set()

    def signed_end(self, frame: SignedFrame) -> bool:
        """Whether the end of the run ``frame`` carries a good tag for this robot's session (or the
        session its rejoin left); the signature is what counts (the metrics in its body are for people)."""
        return frame.signed_for(self.robot, self.key) or frame.signed_for(self.robot, self._ended_key)

    def finish(self) -> None:
        """The run ended: stop, and withdraw the liveliness token (the supervisor stops sending the
        end once every processor's token is gone)."""
        self.ended.set()
        self.rejoin_deadline = None
        token, self._token = self._token, None
        if token is not None:
            try:
                token.undeclare()
            except Exception as exc:  # Zenoh raises its own errors (a closed session)
                print(f"robot {self.robot}: its liveliness token: {short(exc, 200)}", file=self.log, flush=True)

    def gone_since(self, lost_at: float, supervisor: str | None) -> bool:
        """After ``supervisor``'s token went away at ``lost_at``: whether this robot should join
        again (no end of the run, no signed list since, not rejoining already, still its supervisor's)."""
        return (
            not self.ended.is_set()
            and self._last_signed <= lost_at
            and self._previous is None
            and self.supervisor == supervisor
        )

    def on_notice(self, key: str, payload: bytes) -> None:
        """A frame on ``robot/<k>/notice`` (from the worker): the supervisor ended our session."""
        obj = self._open(key, payload)
        if obj is None or obj.get("nonce") != self.nonce or self._previous is not None:
            return
        print(
            f"robot {self.robot}: the supervisor ended its session ({str(obj.get('reason'))[:200]}); joining again",
            file=self.log,
            flush=True,
        )
        self.rejoin(replace=False)

    def rejoin(self, *, replace: bool) -> None:
        """Start a new session (a fresh nonce and key) and join until a supervisor answers.

        With ``replace`` the join is signed with the current session, so a live supervisor that
        still holds it hands the slot over (the supervisor's death may have been a forged signal).
        Its worker resends the join (:meth:`retry_join`) until :attr:`rejoin_timeout` seconds
        have passed, then sets :attr:`lost`.
        """
        self._previous = (self.nonce, self.key or b"") if replace else ("", b"")
        self._ended_key = self.key or self._ended_key
        self.rejoin_deadline = time.monotonic() + self.rejoin_timeout
        old = self._token
        self.nonce, self._keypair, self.key = uuid.uuid4().hex[:16], KeyPair(), None
        self.welcomed.clear()
        self.refusal, self._configuring = None, False
        if old is not None:
            old.undeclare()
        self.begin()
        self.worker.start_rejoining()

    def retry_join(self) -> None:
        """While rejoining (from the worker's one thread): send the join again, or stop (answered,
        the run ended) or give up (past :attr:`rejoin_deadline`: :attr:`lost` is set)."""
        deadline = self.rejoin_deadline
        if deadline is None:
            return
        if self.welcomed.is_set() or self.ended.is_set():
            self.rejoin_deadline = None
            return
        if time.monotonic() > deadline:
            why = f" (the last answer: {self.refusal})" if self.refusal else ""
            print(
                f"robot {self.robot}: no supervisor of system {self.keys.system!r} answered "
                f"within {self.rejoin_timeout:g} s{why}",
                file=self.log,
                flush=True,
            )
            self.rejoin_deadline = None
            self.lost.set()
            return
        self.transport.put(self.keys.robot(self.robot, "join"), self._join_frame())

    def _configure(self, obj: dict[str, Any]) -> None:
        self.layout = TagLayout(int(obj["robots"]), int(obj["payload"]))
        self.name = str(obj["name"])
        program: RobotProgram
        if self.own_program is not None:
            program = self.own_program
        else:
            parts = [parse_program(text, path=f"<{self.name} program {i}>") for i, text in enumerate(obj["programs"])]
            if not parts:
                raise ConfigError("the welcome names no program (a production set has one or more productions)")
            program = parts[0].combine(*parts[1:])
        ps = program.compile(self.layout, self.robot, prefix=f"{self.name}.")
        if not len(ps):
            raise ConfigError("an empty program (a production set has one or more productions)")
        self.production_set = ps
        self.policy = check_policy(str(obj.get("policy", "priority")))
        timeout = obj.get("step_timeout", 2.0)
        if isinstance(timeout, int | float) and 0 < timeout < 3600:
            self.step_timeout = float(timeout)
        bid = obj.get("bid") or {}
        self.bid_params = BidParams(**{k: float(v) for k, v in bid.items() if k in BidParams.__dataclass_fields__})
        print(
            f"robot {self.robot} ({self.name}) joined system {self.keys.system!r}: "
            f"{len(self.production_set)} productions",
            file=self.log,
            flush=True,
        )

    def ready(self, frame: SignedFrame, authentic: bool = False) -> bool:
        """Whether this robot answers a routed list: joined, configured, not rejoining, and the
        frame signed for it under its session key (or, when ``authentic``, the frame already
        checked under another hosted robot's session key and naming this robot among its own)."""
        # a list can overtake the welcome's handling (Zenoh runs callbacks on several threads)
        if not self.welcomed.is_set() and not (self._configuring and self.welcomed.wait(10)):
            return False  # not joined (yet); a welcome being handled on another thread is waited for
        if self._previous is not None or self.production_set is None or self.layout is None:
            return False  # rejoining, or not configured
        if not (authentic and self.robot in frame.tags) and not frame.signed_for(self.robot, self.key):
            if self.robot in frame.tags:
                self.refused_lists += 1  # not signed for this session: never answered, never echoed
            return False
        self._last_signed = time.monotonic()
        return True

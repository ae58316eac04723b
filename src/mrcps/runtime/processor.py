"""A robot processor (the paper's LSI 11/23): its own production set, matched against each list.

It joins the supervisor (``robot/<k>/join``, answered on ``robot/<k>/welcome``) while holding
a liveliness token, receives each list on ``list``, matches its compiled production set
against it, and posts its candidate messages for the next step on ``robot/<k>/post``.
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
from mrcps.matching import make_matcher
from mrcps.mrc.program import RobotProgram, parse_program
from mrcps.mrc.tags import TagLayout
from mrcps.production import ProductionSet
from mrcps.rulefile import read_rule_text
from mrcps.runtime.frames import decode_list, encode_post
from mrcps.runtime.protocol import FrameError, Keys, decode, encode, short
from mrcps.runtime.session import KeyPair, open_supervisor_frame, robot_frame
from mrcps.runtime.transport import Transport
from mrcps.selection import Producers, candidates, check_policy
from mrcps.system import AUTO_ARRAY_THRESHOLD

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
    ) -> None:
        self.transport, self.keys, self.robot, self.log = transport, keys, robot, log
        self.nonce = uuid.uuid4().hex[:16]
        self._keypair = KeyPair()
        self.supervisor_key = supervisor_key
        self.key: bytes | None = None  # the session key, from the welcome
        self.supervisor: str | None = None  # the supervisor's liveliness token id, from the welcome
        self._previous: tuple[str, bytes] | None = None  # the session a rejoin replaces
        self._token: Any = None
        self._subscribed = False
        self.lost = threading.Event()  # set when the supervisor is gone and none answered a rejoin
        self.rejoin_timeout = 30.0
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
        self.steps = 0
        self._matcher: Any = None
        self._producers: Producers | None = None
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
        t, k = self.transport, self.robot
        join = self._join_frame()
        waited = 0.0
        while not self.welcomed.is_set():
            t.put(self.keys.robot(k, "join"), join)
            if self.welcomed.wait(0.25):
                break
            waited += 0.25
            if waited >= timeout:
                raise ConfigError(
                    f"robot {k}: no answer from a supervisor of system {self.keys.system!r} within {timeout:g} s"
                )
        if self.refusal is not None:
            raise ConfigError(f"robot {k}: the supervisor refused to let it join: {self.refusal}")

    def begin(self) -> None:
        """Subscribe, declare the liveliness token and send one join (without waiting for the answer)."""
        t, k = self.transport, self.robot
        if not self._subscribed:
            self._subscribed = True
            t.subscribe(self.keys.robot(k, "welcome"), self._on_welcome)
            t.subscribe(self.keys.robot(k, "notice"), self._on_notice)
            t.subscribe(self.keys.list, self._on_list)
            t.subscribe(self.keys.end, self._on_end)
            t.watch_liveliness(self.keys.key("supervisor", "*"), self._on_supervisor)
        self._token = t.declare_token(self.keys.alive(k, self.nonce))
        t.put(self.keys.robot(k, "join"), self._join_frame())

    def _join_frame(self) -> bytes:
        body = {
            "robot": self.robot,
            "nonce": self.nonce,
            "program": self.own_program is not None,
            "dh": self._keypair.public_hex,
            "previous": self._previous[0] if self._previous else None,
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

    def _on_welcome(self, key: str, payload: bytes) -> None:
        try:
            (count,) = struct.unpack_from(">I", payload)
            obj = decode(payload[4 + 20 * count :])
        except (FrameError, struct.error):
            return
        if obj.get("nonce") != self.nonce or self.welcomed.is_set():
            return
        if self.supervisor_key is not None and obj.get("dh") != self.supervisor_key:
            return  # not the pinned supervisor
        self._configuring = True
        try:
            session_key = self._keypair.session_key(obj.get("dh"), f"{self.keys.system}/{self.robot}/{self.nonce}")
            open_supervisor_frame(self.robot, session_key, key, payload)
        except FrameError:
            if obj.get("accepted") or self.supervisor_key is not None:
                self._configuring = False
                return  # not from the supervisor that answered this join
        if not obj.get("accepted"):
            self.refusal = str(obj.get("reason", "refused"))[:200]
            self.welcomed.set()
            return
        try:
            self._configure(obj)
        except (MrcpsError, KeyError, TypeError, ValueError) as exc:
            self.refusal = f"bad welcome: {exc}"
        else:
            self.key, self.supervisor = session_key, str(obj.get("supervisor"))
            if self._previous is not None:
                print(f"robot {self.robot}: joined again", file=self.log, flush=True)
            self._previous = None
        self.welcomed.set()

    def _on_end(self, key: str, payload: bytes) -> None:
        if self._open(key, payload) is not None:
            self.ended.set()

    def _on_notice(self, key: str, payload: bytes) -> None:
        obj = self._open(key, payload)
        if obj is None or obj.get("nonce") != self.nonce or self._previous is not None:
            return
        print(
            f"robot {self.robot}: the supervisor ended its session ({str(obj.get('reason'))[:200]}); joining again",
            file=self.log,
            flush=True,
        )
        self.rejoin(replace=False)

    def _on_supervisor(self, key: str, alive: bool) -> None:
        if alive or self.supervisor is None or key != self.keys.key("supervisor", self.supervisor):
            return
        threading.Thread(target=self._supervisor_gone, args=(self.supervisor,), daemon=True).start()

    def _supervisor_gone(self, supervisor: str) -> None:
        # the end of a run can arrive after the token's withdrawal (it may travel through other peers),
        # and a signed list after it shows the supervisor alive (the withdrawal was forged or transient)
        lost_at = time.monotonic()
        if self.ended.wait(self.END_GRACE + 2 * self.step_timeout) or self._last_signed > lost_at:
            return
        if self._previous is not None or self.supervisor != supervisor:
            return
        print(f"robot {self.robot}: the supervisor is gone; joining again", file=self.log, flush=True)
        self.rejoin(replace=True)

    def rejoin(self, *, replace: bool) -> None:
        """Start a new session (a fresh nonce and key) and join until a supervisor answers.

        With ``replace`` the join is signed with the current session, so a live supervisor that
        still holds it hands the slot over (the supervisor's death may have been a forged signal).
        Gives up after :attr:`rejoin_timeout` seconds and sets :attr:`lost`.
        """
        self._previous = (self.nonce, self.key or b"") if replace else ("", b"")
        old = self._token
        self.nonce, self._keypair, self.key = uuid.uuid4().hex[:16], KeyPair(), None
        self.welcomed.clear()
        self.refusal, self._configuring = None, False
        if old is not None:
            old.undeclare()
        self.begin()
        threading.Thread(target=self._retry_join, args=(self.nonce,), daemon=True).start()

    def _retry_join(self, nonce: str) -> None:
        deadline = time.monotonic() + self.rejoin_timeout
        while not self.welcomed.wait(0.25):
            if self.nonce != nonce or self.ended.is_set():
                return
            if time.monotonic() > deadline:
                print(
                    f"robot {self.robot}: no supervisor of system {self.keys.system!r} answered "
                    f"within {self.rejoin_timeout:g} s",
                    file=self.log,
                    flush=True,
                )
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
            program = parts[0].combine(*parts[1:]) if parts else RobotProgram((), 3)
        self.production_set = ps = program.compile(self.layout, self.robot, prefix=f"{self.name}.")
        self._matcher = make_matcher(ps, "hash" if len(ps) <= AUTO_ARRAY_THRESHOLD else "numba")
        # the candidates' order is ``robot << 32 | index``, as in the in-process system's one compiled set
        self._producers = Producers.of(ps, group=self.robot - 1)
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

    def _on_list(self, key: str, payload: bytes) -> None:
        # a list can overtake the welcome's handling (Zenoh runs callbacks on several threads)
        if not self.welcomed.is_set() and not (self._configuring and self.welcomed.wait(10)):
            return  # not joined (yet); a welcome being handled on another thread is waited for
        if self._previous is not None or self.production_set is None:
            return  # rejoining, or not configured
        if self.layout is None:
            return
        try:
            body = open_supervisor_frame(self.robot, self.key, key, payload)
        except FrameError:
            self.refused_lists += 1  # not signed for this session: never answered, never echoed
            return
        self._last_signed = time.monotonic()
        width = self.layout.width
        try:
            step, values = decode_list(body, self.keys.system, width)
        except FrameError as exc:
            print(f"robot {self.robot}: refused a list frame: {short(exc, 200)}", file=self.log, flush=True)
            return
        assert self._producers is not None  # set with the production set
        sat = self._matcher.satisfied_ints(values) if values else []  # nothing fires on an empty list
        cands = candidates(self._producers, sat, self.policy, bid_params=self.bid_params)
        fired = [self.production_set[i].label for i in sat]
        post = encode_post(self.keys.system, step + 1, self.robot, self.nonce, width, cands, fired)
        session_key = self.key
        if session_key is None:
            return
        where = self.keys.robot(self.robot, "post")
        self.transport.put(where, robot_frame(session_key, where, post))
        self.steps += 1

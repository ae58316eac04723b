"""A robot processor (the paper's LSI 11/23): its own production set, matched against each list.

It joins the supervisor (``robot/<k>/join``, answered on ``robot/<k>/welcome``) while holding
a liveliness token, receives each list on ``list``, matches its compiled production set
against it, and posts its candidate messages for the next step on ``robot/<k>/post``.
"""

from __future__ import annotations

import sys
import threading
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
from mrcps.runtime.protocol import FrameError, Keys, decode, encode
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
    """

    def __init__(
        self,
        transport: Transport,
        keys: Keys,
        robot: int,
        *,
        program: str | Path | None = None,
        log: TextIO = sys.stderr,
    ) -> None:
        self.transport, self.keys, self.robot, self.log = transport, keys, robot, log
        self.nonce = uuid.uuid4().hex[:16]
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
        t.subscribe(self.keys.robot(k, "welcome"), self._on_welcome)
        t.subscribe(self.keys.list, self._on_list)
        t.subscribe(self.keys.end, lambda key, payload: self.ended.set())
        t.declare_token(self.keys.alive(k, self.nonce))
        t.put(self.keys.robot(k, "join"), self._join_frame())

    def _join_frame(self) -> bytes:
        return encode({"robot": self.robot, "nonce": self.nonce, "program": self.own_program is not None})

    def _on_welcome(self, key: str, payload: bytes) -> None:
        try:
            obj = decode(payload)
        except FrameError:
            return
        if obj.get("nonce") != self.nonce or self.welcomed.is_set():
            return
        if not obj.get("accepted"):
            self.refusal = str(obj.get("reason", "refused"))
            self.welcomed.set()
            return
        try:
            self._configure(obj)
        except (MrcpsError, KeyError, TypeError, ValueError) as exc:
            self.refusal = f"bad welcome: {exc}"
        self.welcomed.set()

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
        if not self.welcomed.wait(10) or self.production_set is None or self.layout is None:
            return
        try:
            obj = decode(payload)
            step, messages = obj["step"], obj["messages"]
            if type(step) is not int or not isinstance(messages, list):
                raise FrameError("a list frame needs an integer step and a list of messages")
            width = self.layout.width
            values = []
            for m in messages:
                if not isinstance(m, str) or len(m) != width or set(m) - {"0", "1"}:
                    raise FrameError(f"list message {m!r} is not a {width}-bit message")
                values.append(int(m, 2))
        except (FrameError, KeyError) as exc:
            print(f"robot {self.robot}: refused a list frame: {exc}", file=self.log, flush=True)
            return
        assert self._producers is not None  # set with the production set
        sat = self._matcher.satisfied_ints(values) if values else []  # nothing fires on an empty list
        cands = candidates(self._producers, sat, self.policy, bid_params=self.bid_params)
        post = {
            "step": step + 1,
            "robot": self.robot,
            "nonce": self.nonce,
            "fired": [self.production_set[i].label for i in sat],
            "candidates": [[format(c.message, f"0{width}b"), c.priority, c.strength, c.order] for c in cands],
        }
        self.transport.put(self.keys.robot(self.robot, "post"), encode(post))
        self.steps += 1

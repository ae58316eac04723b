"""The system supervisor (the paper's VAX 11/780): the message list, the world, the robots' bodies.

Synchronous steps: publish list ``t``; gather each live robot processor's post for step
``t + 1`` (or time out); merge them with capacity selection exactly as the in-process system
does (:meth:`mrcps.mrc.system.MRCSystem.step_with`); run the commands and the world; publish
each robot's effector commands (channel 2); checkpoint; go on.

Faults: a processor that dies (its liveliness token disappears) or stalls past the step
timeout is marked absent; its segment stays empty and its robot halts; the others go on; it
may join again. Each event is one line on stderr naming the robot. Frames are validated
(:func:`mrcps.runtime.protocol.parse_post`); refused ones are logged and never reach the list.
"""

from __future__ import annotations

import dataclasses
import os
import pickle
import queue
import sys
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any, TextIO

from mrcps.errors import ConfigError
from mrcps.mrc.system import MRCStepRecord, RobotPosting
from mrcps.rulefile import read_rule_text
from mrcps.runtime.protocol import FrameError, Keys, decode, encode, parse_post
from mrcps.runtime.transport import Transport
from mrcps.sim.scenario import Scenario
from mrcps.sim.simulation import Simulation
from mrcps.trace import StepRecord
from mrcps.world import Posting

__all__ = ["Supervisor"]


class Supervisor:
    """Runs a scenario with remote robot processors.

    Args:
        scenario: the scenario.
        transport: the supervisor's connection.
        keys: the system's keys.
        seed: overrides the scenario's seed.
        step_timeout: seconds to wait for the posts of one step.
        log: where events go.
        checkpoint: a file written after every step (step, list, world, random state).
        resume: a checkpoint to continue from.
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
    ) -> None:
        self.transport, self.keys, self.log = transport, keys, log
        self.step_timeout = step_timeout
        self.checkpoint = Path(checkpoint) if checkpoint else None
        self.step = 0
        self.last: list[str] = []
        if resume is not None:
            self.sim, self.step, self.last = _load_checkpoint(Path(resume))
        else:
            self.sim = Simulation(scenario, seed=seed)
        self.scenario = scenario
        self.n = self.sim.n
        self.accepted: dict[int, str] = {}
        self.alive: set[tuple[int, str]] = set()
        self.live: set[int] = set()
        self.absent_log: list[tuple[int, int, str]] = []
        self.refused_frames = 0
        self._events: queue.Queue[tuple[str, str, Any]] = queue.Queue()
        transport.subscribe(keys.key("robot", "*", "join"), lambda k, p: self._events.put(("join", k, p)))
        transport.subscribe(keys.key("robot", "*", "post"), lambda k, p: self._events.put(("post", k, p)))
        transport.watch_liveliness(keys.key("alive", "**"), lambda k, a: self._events.put(("alive", k, a)))
        self._pending_posts: dict[int, RobotPosting] = {}
        self._expected = 0

    # --- events -----------------------------------------------------------------------------

    def _say(self, text: str) -> None:
        print(text, file=self.log, flush=True)

    def _robot_of(self, key: str) -> int | None:
        parts = key.split("/")
        try:
            return int(parts[3])
        except (IndexError, ValueError):
            return None

    def _handle(self, kind: str, key: str, data: Any) -> None:
        k = self._robot_of(key)
        if kind == "alive":
            nonce = key.split("/")[-1]
            if k is None:
                return
            if data:
                self.alive.add((k, nonce))
            else:
                self.alive.discard((k, nonce))
                if self.accepted.get(k) == nonce:
                    del self.accepted[k]
                    self._mark_absent(k, "its processor died (liveliness lost)")
            return
        if k is None or not 1 <= k <= self.n:
            self.refused_frames += 1
            self._say(f"refused a {kind} frame on {key}: unknown robot id (the system has robots 1..{self.n})")
            return
        if kind == "join":
            self._join(k, data)
        else:
            self._post(k, data)

    def _join(self, k: int, payload: bytes) -> None:
        try:
            obj = decode(payload)
            nonce = obj.get("nonce")
            if obj.get("robot") != k or not isinstance(nonce, str) or not nonce:
                raise FrameError("a join needs the robot's id and a nonce")
        except FrameError as exc:
            self.refused_frames += 1
            self._say(f"refused a join frame for robot {k}: {exc}")
            return
        current = self.accepted.get(k)
        if current == nonce:  # a repeated join: answer again
            self._welcome(k, nonce, obj)
            return
        if current is not None and (k, current) in self.alive:
            self.refused_frames += 1
            self._say(f"refused a second process claiming robot {k}: robot {k} is already live")
            self.transport.put(
                self.keys.robot(k, "welcome"),
                encode({"robot": k, "nonce": nonce, "accepted": False, "reason": f"robot {k} is already live"}),
            )
            return
        self.accepted[k] = nonce
        self.live.add(k)
        self._say(f"robot {k} ({self.sim.mrc.specs[k - 1].name}) joined")
        self._welcome(k, nonce, obj)

    def _welcome(self, k: int, nonce: str, obj: dict[str, Any]) -> None:
        spec = self.sim.mrc.specs[k - 1]
        texts = [read_rule_text(p) for p in spec.program.path.split("+") if Path(p).is_file()]
        self.transport.put(
            self.keys.robot(k, "welcome"),
            encode(
                {
                    "robot": k,
                    "nonce": nonce,
                    "accepted": True,
                    "reason": None,
                    "name": spec.name,
                    "robots": self.n,
                    "payload": self.sim.layout.payload,
                    "programs": texts,
                    "policy": self.sim.mrc.policy,
                    "bid": dataclasses.asdict(self.sim.mrc.bid_params),
                }
            ),
        )

    def _post(self, k: int, payload: bytes) -> None:
        try:
            posting = parse_post(
                decode(payload),
                key_robot=k,
                expected_step=self._expected,
                nonce=self.accepted.get(k),
                layout=self.sim.layout,
            )
        except FrameError as exc:
            self.refused_frames += 1
            self._say(f"refused a post from robot {k}: {exc}")
            return
        if k not in self.live:
            self.live.add(k)
            self._say(f"robot {k} is back at step {self._expected}")
        self._pending_posts[k] = posting

    def _mark_absent(self, k: int, why: str) -> None:
        if k in self.live:
            self.live.discard(k)
            self.absent_log.append((self.step, k, why))
            self._say(
                f"robot {k} ({self.sim.mrc.specs[k - 1].name}) marked absent at step {self.step}: {why}; "
                "its segment stays empty and its robot halts"
            )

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
        self._expected = step
        self._pending_posts = {}
        start = time.monotonic()
        deadline = start + self.step_timeout
        resent = False
        while not self.live <= set(self._pending_posts) and time.monotonic() < deadline:
            if not resent and time.monotonic() - start > self.step_timeout / 2:
                self._publish_list()  # once, for a processor that missed it (its answer is idempotent)
                resent = True
            self._drain(
                min(deadline, start + self.step_timeout / 2) - time.monotonic()
                if not resent
                else deadline - time.monotonic()
            )
        while not self._events.empty():  # handle what already arrived (deaths, late joins)
            self._drain(0)
        for k in sorted(self.live - set(self._pending_posts)):
            self._mark_absent(k, f"stalled: no post for step {step} within {self.step_timeout * 1000:g} ms")
        return [self._pending_posts.get(k) if k in self.live else None for k in range(1, self.n + 1)]

    def run(self, steps: int) -> Iterator[MRCStepRecord]:
        """Run to step ``steps``, yielding every step's record (after a resume, from the next step).

        The steps go through the one run loop (:meth:`mrcps.system.ProductionSystem.run`) with the
        simulation as the outside world; only making a step differs: the robot processors match.
        """
        sim, mrc = self.sim, self.sim.mrc
        resume = bool(self.last) or self.step > 0
        world = _GatheringWorld(self)
        for record in mrc.run((), world, max_steps=steps, step=world.step, resume=resume):
            assert isinstance(record, MRCStepRecord)
            self.step = record.step
            self.last = record.messages
            if record.step > 0:
                for r in record.robots:
                    self.transport.put(
                        self.keys.robot(r.index, "cmd"),
                        encode(
                            {
                                "step": self.step,
                                "commands": r.commands,
                                "refused": [
                                    {"command": o.name, "reason": o.reason} for o in r.outcomes if not o.applied
                                ],
                            }
                        ),
                    )
            self._save()
            yield record
        self.transport.put(self.keys.end, encode({"step": self.step, "metrics": sim.metrics_json()}))

    def _publish_list(self) -> None:
        self.transport.put(
            self.keys.list, encode({"step": self.step, "width": self.sim.layout.width, "messages": self.last})
        )

    def _save(self) -> None:
        if self.checkpoint is None:
            return
        tmp = self.checkpoint.with_suffix(self.checkpoint.suffix + ".tmp")
        with tmp.open("wb") as f:
            pickle.dump({"format": "mrcps-checkpoint-2", "step": self.step, "list": self.last, "sim": self.sim}, f)
        os.replace(tmp, self.checkpoint)


class _GatheringWorld:
    """The simulation as the run's outside world, with the robot processors' posts gathered first.

    Before the world posts into list ``t`` the supervisor publishes list ``t - 1``, gathers the
    processors' posts and halts the robots that are absent (so the world's motion detector already
    sees them halted); the step then merges the gathered posts.
    """

    def __init__(self, supervisor: Supervisor) -> None:
        self.supervisor = supervisor
        self.sim = supervisor.sim
        self._postings: list[RobotPosting | None] = []

    def post(self, step: int) -> Posting:
        if step > 0:
            sup, mrc = self.supervisor, self.sim.mrc
            sup._publish_list()
            self._postings = sup._gather(step)
            for k, p in enumerate(self._postings, 1):
                if p is None:
                    robot = mrc.robots[k - 1]
                    robot.state = replace(robot.state, motion=None)
        return self.sim.post(step)

    def read(self, record: StepRecord) -> None:
        self.sim.read(record)

    def has_more(self, step: int) -> bool:
        return self.sim.has_more(step)

    def step(self, external: Posting) -> MRCStepRecord:
        """One step made by the robot processors: merge the posts gathered for it."""
        return self.sim.mrc.step_with(external, self._postings)


def _load_checkpoint(path: Path) -> tuple[Simulation, int, list[str]]:
    try:
        with path.open("rb") as f:
            data = pickle.load(f)
    except (OSError, pickle.UnpicklingError, EOFError) as exc:
        raise ConfigError(f"--resume: cannot read checkpoint {path}: {exc}") from None
    if not isinstance(data, dict) or data.get("format") != "mrcps-checkpoint-2":
        raise ConfigError(f"--resume: {path} is not an mrcps checkpoint")
    sim = data["sim"]
    sim.mrc.surroundings = sim
    return sim, int(data["step"]), list(data["list"])

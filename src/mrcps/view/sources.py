"""Where the web view's frames come from: an in-process simulation, a trace file, or a running supervisor.

Every source fills a :class:`FrameStore` (thread-safe; the server reads it from its event loop):
:func:`simulate` runs a :class:`~mrcps.sim.simulation.Simulation` on a thread, :func:`read_trace`
loads a ``--trace`` file (today's lines or the versioned trace with its header line), and
:class:`ListSubscriber` subscribes to the supervisor's list over the network as any client can:
one wildcard subscription, ``mrcps/<system>/list/**`` (it matches today's ``list`` key and
segment-routed keys under it), the signed envelope skipped without checking (a viewer holds no
session key; it shows, it never answers), the binary list frame decoded and checked as the
robots check it; publications of one step on several keys are merged into that step's list.
"""

from __future__ import annotations

import json
import struct
import threading
import time
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mrcps.bits import to_bits
from mrcps.errors import ConfigError, MrcpsError
from mrcps.files import read_lines
from mrcps.runtime.frames import HEADER, decode_list
from mrcps.runtime.protocol import FrameError
from mrcps.runtime.session import SUPERVISOR_TAG
from mrcps.sim.simulation import Simulation
from mrcps.sim.tracefile import is_header, json_lines
from mrcps.view.frames import frame_from_trace, frame_of, frame_of_list

__all__ = ["FrameStore", "ListSubscriber", "list_body", "read_trace", "simulate"]


class FrameStore:
    """The frames seen so far, each kept as compressed JSON, and a small summary of each for the plots.

    Frames arrive in step order; a frame for a step already held replaces it (a list published
    on several keys is merged step by step). A frame of 1,024 robots is a few megabytes of JSON:
    the store keeps it deflated (level 1) and serves it as it is kept.

    Attributes:
        header: the run's header (:func:`mrcps.view.frames.header_of`).
        done: set when the source has no more frames.
        error: a source's failure, one line, when it stopped on one.
    """

    def __init__(self, header: dict[str, Any]) -> None:
        self.header = header
        self.done = threading.Event()
        self.error: str | None = None
        self._summaries: list[dict[str, Any]] = []
        self._frames: dict[int, bytes] = {}
        self._where: dict[int, int] = {}
        self._lock = threading.Lock()

    def add(self, frame: dict[str, Any]) -> None:
        """Keep ``frame`` (replacing the frame of its step, if any)."""
        step = int(frame["step"])
        data = zlib.compress(json.dumps(frame).encode(), 1)
        metrics = {k: v for k, v in (frame.get("metrics") or {}).items() if isinstance(v, int | float)}
        summary = {"step": step, "messages": len(frame.get("messages", ())), "metrics": metrics}
        with self._lock:
            k = self._where.get(step)
            if k is None:
                self._where[step] = len(self._summaries)
                self._summaries.append(summary)
            else:
                self._summaries[k] = summary
            self._frames[step] = data

    def since(self, n: int) -> list[dict[str, Any]]:
        """The summaries (``{"step", "messages", "metrics"}``) of the frames from the ``n``-th on."""
        with self._lock:
            return self._summaries[n:]

    def frame(self, step: int) -> bytes | None:
        """The deflated JSON of step ``step``'s frame, or ``None``."""
        with self._lock:
            return self._frames.get(step)

    def first(self) -> dict[str, Any] | None:
        """The first frame, parsed."""
        with self._lock:
            data = self._frames.get(self._summaries[0]["step"]) if self._summaries else None
        return None if data is None else dict(json.loads(zlib.decompress(data)))

    def __len__(self) -> int:
        with self._lock:
            return len(self._summaries)


def simulate(sim: Simulation, steps: int, store: FrameStore, stop: threading.Event, rate: float | None) -> None:
    """Run ``sim`` for ``steps`` steps into ``store`` (at most ``rate`` steps a second), until ``stop``."""
    delay = 1.0 / rate if rate else 0.0
    try:
        for record in sim.run(steps):
            store.add(frame_of(sim, record))
            if stop.is_set():
                break
            if delay:
                time.sleep(delay)
    except MrcpsError as exc:
        store.error = str(exc)
    finally:
        store.done.set()


def read_trace(path: Path, store: FrameStore, sim: Simulation | None = None) -> None:
    """Load trace ``path`` into ``store``: its header line (if any) and its step lines (an unversioned
    trace's messages decoded as ``sim``'s, when given).

    Raises:
        ConfigError: a line that is not a JSON object with an integer ``step``, naming the line.
    """
    for n, line in json_lines(read_lines(path, "trace"), path):
        if n == 1 and is_header(line):
            store.header.update(line)
            continue
        if not isinstance(line.get("step"), int):
            raise ConfigError(f"{path}:{n}: a step line needs an integer 'step'")
        store.add(frame_from_trace(line, sim))
    first = store.first()
    if first is None:
        raise ConfigError(f"{path}: no step lines")
    if not store.header.get("robots"):
        store.header["robots"] = len(first["world"]["robots"])
    store.done.set()


def list_body(payload: bytes) -> bytes:
    """The list frame inside a supervisor's signed envelope (tags skipped, not checked).

    Raises:
        FrameError: an envelope shorter than it says.
    """
    if len(payload) < 4:
        raise FrameError("a supervisor frame needs its tag count")
    (count,) = struct.unpack_from(">I", payload)
    start = 4 + count * (4 + SUPERVISOR_TAG)  # each tag entry: the robot (uint32) and its tag
    if start > len(payload):
        raise FrameError(f"a supervisor frame announces {count} tags but has {len(payload)} bytes")
    return payload[start:]


class ListSubscriber:
    """Subscribes to the supervisor's list and fills a store with each step's list.

    Args:
        endpoint: the Zenoh endpoint to connect to (``tcp/127.0.0.1:PORT``).
        system: the system name (``*``: any).
        store: where frames go.
        sim: a simulation of the scenario whose messages these are (to decode them), or ``None`` (raw bits).
        log: where refused frames are reported.
    """

    def __init__(
        self,
        endpoint: str,
        system: str,
        store: FrameStore,
        sim: Simulation | None,
        log: Callable[[str], None],
    ) -> None:
        from mrcps.runtime.zenoh_transport import ZenohTransport

        self.store, self.sim, self.log = store, sim, log
        self._lists: dict[int, set[str]] = {}
        self._lock = threading.Lock()
        self.transport = ZenohTransport(["tcp/127.0.0.1:0"], [endpoint])
        self.key = f"mrcps/{system}/list/**"
        self.transport.subscribe(self.key, self._on_list)

    def _on_list(self, key: str, payload: bytes) -> None:
        system = key.split("/")[1]
        try:
            body = list_body(payload)
            if len(body) < HEADER.size:
                raise FrameError(f"a list frame of {len(body)} bytes is shorter than its header")
            width = HEADER.unpack_from(body)[8]
            step, values = decode_list(body, system, width)
        except FrameError as exc:
            self.log(f"mrcps view: refused a frame on {key}: {exc}")
            return
        with self._lock:
            merged = self._lists.setdefault(step, set())
            merged.update(to_bits(v, width) for v in values)
            messages = sorted(merged)
            for old in [s for s in self._lists if s < step - 8]:
                del self._lists[old]  # a step's segments arrive together: keep only the recent ones
        self.store.add(frame_of_list(step, messages, self.sim))

    def close(self) -> None:
        """Close the session."""
        self.transport.close()

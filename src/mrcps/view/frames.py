"""What the web view draws: a *header* for a run and one *frame* per step, as plain JSON objects.

A frame keeps the trace line's keys (``step``; ``messages``, ``external``, ``dropped`` as sorted
bit strings; ``fired``; ``robots``: per robot what it fired, commanded and had refused, only the
robots that did something) and adds what the page draws: ``decoded`` (one entry per message of
``messages``: the segment's robot and kind and the meaning of the payload through the codebook,
the camera coding or the supervisor's lock codec), ``world`` (``{"robots": [[x, y, heading], …],
"occupants": [[kind, x, y], …]}``), ``locks`` (the holder of every quadrant, 0 for none, or
``null``) and ``metrics`` (run totals so far). Frames come from a running :class:`Simulation`
(:func:`frame_of`), from a trace line (:func:`frame_from_trace`) or from a bare list received
over the network (:func:`frame_of_list`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from mrcps.errors import MessageError, WidthError
from mrcps.mrc.tags import TagLayout
from mrcps.sim.camera import decode_image
from mrcps.sim.locks import GRANT, LEFT, MOTION, NEED, REQUEST, UNLOCK, SupervisorCodec
from mrcps.sim.simulation import METRICS, Simulation
from mrcps.sim.world import KINDS
from mrcps.trace import StepRecord

__all__ = ["Decoder", "frame_from_trace", "frame_of", "frame_of_list", "header_of"]

_SUPERVISOR = {MOTION: "MOTION", NEED: "NEED", GRANT: "GRANT", LEFT: "LEFT"}
_ROBOT_LOCK = {REQUEST: "REQUEST (Lock)", UNLOCK: "UNLOCK"}


class Decoder:
    """Takes a system's messages apart: segment, and the payload's meaning.

    Args:
        layout: the tag layout.
        codebooks: each robot's control codebook as payload bits → command name (robot ``j`` at ``j - 1``).
        codec: the supervisor's lock codec, when the scenario has locks or the motion detector.
    """

    def __init__(
        self, layout: TagLayout, codebooks: Sequence[Mapping[str, str]], codec: SupervisorCodec | None = None
    ) -> None:
        self.layout, self.codebooks, self.codec = layout, codebooks, codec

    @classmethod
    def of(cls, sim: Simulation) -> Decoder:
        """The decoder of a simulation's system."""
        books = []
        seen: dict[int, dict[str, str]] = {}
        for book in sim.mrc.codebooks:
            books.append(seen.setdefault(id(book), {code: str(cmd) for code, cmd in book.items()}))
        codec = sim.codec if (sim.cfg.locks or sim.cfg.motion_detector) else None
        return cls(sim.layout, books, codec)

    def decode(self, message: str) -> dict[str, Any]:
        """``{"robot": j or None, "kind": …, "payload": …, "meaning": …}`` (kind ``unknown`` outside every segment)."""
        try:
            d = self.layout.decode(message)
        except (MessageError, WidthError):
            return {"robot": None, "kind": "unknown", "payload": message, "meaning": "in no segment"}
        return {"robot": d.robot, "kind": d.kind, "payload": d.payload, "meaning": self._meaning(d.robot, d.kind, d)}

    def _meaning(self, robot: int | None, kind: str, d: Any) -> str:
        payload: str = d.payload
        lay = self.layout
        if kind == "control" and robot is not None:
            return self.codebooks[robot - 1].get(payload, "no command in the codebook")
        if kind == "external" and len(payload) >= 3:
            img = decode_image(payload[:3])
            return f"camera: {img['object']} ({img['range']})"
        codec = self.codec
        if codec is not None and kind in ("global", "posted-global") and lay.content_bits >= 2 + codec.qbits:
            to, content = int(payload[: lay.primary_bits], 2), payload[lay.primary_bits :]
            typ, q = int(content[:2], 2), int(content[2 : 2 + codec.qbits] or "0", 2)
            if kind == "global":
                return f"supervisor to robot {to}: {_SUPERVISOR[typ]} quadrant {q}"
            if to == 0 and typ in _ROBOT_LOCK:
                return f"to the supervisor: {_ROBOT_LOCK[typ]} quadrant {q}"
        if kind == "posted-global" and d.addressee is not None:
            return f"to robot {d.addressee}" if d.addressee else "to every robot"
        return ""

    def decode_all(self, messages: Sequence[str]) -> list[dict[str, Any]]:
        """:meth:`decode` for each message."""
        return [self.decode(m) for m in messages]


def header_of(sim: Simulation, source: str) -> dict[str, Any]:
    """The run's header: scenario, arena, robots and the metric names."""
    cfg = sim.cfg
    return {
        "source": source,
        "scenario": sim.scenario.name,
        "seed": sim.seed,
        "robots": sim.n,
        "names": [spec.name for spec in sim.mrc.specs],
        "width": sim.layout.width,
        "arena": {
            "width": cfg.width,
            "height": cfg.height,
            "grid": list(cfg.grid),
            "cone": cfg.cone_half_angle,
            "range": cfg.vision_range,
            "robot_radius": cfg.robot_radius,
            "locks": cfg.locks,
        },
        "metrics": [*METRICS, "payoff"],
    }


def _acted(record: StepRecord) -> dict[str, Any]:
    """Per robot that fired or commanded something: ``{"fired", "commands", "refused"}`` (the others are left out)."""
    robots = getattr(record, "robots", None)
    if robots is None:
        return {}
    out = {}
    for r in robots:
        refused = [f"{o.name} ({o.reason})" for o in r.outcomes if not o.applied]
        if r.fired or r.commands or refused:
            out[str(r.index)] = {"fired": r.fired, "commands": r.commands, "refused": refused}
    return out


def frame_of(sim: Simulation, record: StepRecord, decoder: Decoder) -> dict[str, Any]:
    """The frame of step ``record.step`` of ``sim``, taken right after the step ran."""
    b, occ = sim.bodies, sim.occupants
    headings = [r.state.heading for r in sim.mrc.robots]
    robots = [
        [round(x, 3), round(y, 3), round(h, 2)] for x, y, h in zip(b.x.tolist(), b.y.tolist(), headings, strict=True)
    ]
    occupants = [
        [KINDS[k], round(x, 3), round(y, 3)]
        for k, x, y in zip(occ.kind.tolist(), occ.x.tolist(), occ.y.tolist(), strict=True)
    ]
    metrics: dict[str, Any] = sim.metrics.totals()
    metrics["robot_collisions"] = sim.collisions_total
    metrics["payoff"] = round(sum(sim.payoff), 6)
    messages = record.messages
    return {
        "step": record.step,
        "messages": messages,
        "fired": record.fired,
        "dropped": record.dropped,
        "external": record.external,
        "decoded": decoder.decode_all(messages),
        "robots": _acted(record),
        "world": {"robots": robots, "occupants": occupants},
        "locks": sim.locks.holder.tolist() if sim.locks is not None else None,
        "metrics": metrics,
    }


def _poses(world: Any) -> tuple[list[list[Any]], list[list[Any]]]:
    """Robots ``[x, y, heading]`` and occupants ``[kind, x, y]`` from a trace line's ``world``, old or new."""
    if not isinstance(world, dict):
        return [], []
    if "robots" not in world:  # today's trace: {"<robot>": [x, y]}
        keys = sorted(world, key=int)
        return [[*world[k][:2], None] for k in keys], []

    def pose(r: Any, fields: tuple[str, ...]) -> list[Any]:
        if isinstance(r, dict):
            return [r.get(f) for f in fields]
        return list(r)

    robots = [pose(r, ("x", "y", "heading")) for r in world.get("robots", [])]
    occupants = [pose(o, ("kind", "x", "y")) for o in world.get("occupants", [])]
    return robots, occupants


def frame_from_trace(line: Mapping[str, Any], decoder: Decoder | None) -> dict[str, Any]:
    """The frame of one trace step line (today's ``world`` of positions, or the versioned one)."""
    messages = list(line.get("messages", []))
    robots, occupants = _poses(line.get("world"))
    acted = {}
    for j, r in (line.get("robots") or {}).items():
        refused = [f"{x.get('command')} ({x.get('reason')})" for x in r.get("refused", [])]
        if r.get("fired") or r.get("commands") or refused:
            acted[str(j)] = {"fired": r.get("fired", []), "commands": r.get("commands", []), "refused": refused}
    return {
        "step": int(line["step"]),
        "messages": messages,
        "fired": list(line.get("fired", [])),
        "dropped": list(line.get("dropped", [])),
        "external": list(line.get("external", [])),
        "decoded": decoder.decode_all(messages) if decoder is not None else [_raw(m) for m in messages],
        "robots": acted,
        "world": {"robots": robots, "occupants": occupants},
        "locks": line.get("locks"),
        "metrics": dict(line.get("metrics") or {}),
    }


def _raw(message: str) -> dict[str, Any]:
    return {"robot": None, "kind": "unknown", "payload": message, "meaning": ""}


def frame_of_list(step: int, messages: Sequence[str], decoder: Decoder | None) -> dict[str, Any]:
    """The frame of a bare list (what a subscriber to the supervisor's list key receives)."""
    ordered = sorted(messages)
    return {
        "step": step,
        "messages": ordered,
        "fired": [],
        "dropped": [],
        "external": [],
        "decoded": decoder.decode_all(ordered) if decoder is not None else [_raw(m) for m in ordered],
        "robots": {},
        "world": {"robots": [], "occupants": []},
        "locks": None,
        "metrics": {},
    }

"""What the web view draws: the trace's own header and step lines (:mod:`mrcps.sim.tracefile`).

A *frame* is a step line of the versioned trace, built by the one builder
(:func:`mrcps.sim.tracefile.step_line`) from a running simulation, read from a trace file, or
made from a bare list received over the network (:func:`frame_of_list`: only ``messages`` and
their decoded ``list`` are known then). A trace written before the versioned format (its
``world`` a ``{"<robot>": [x, y]}`` map) is read too (:func:`frame_from_trace`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from mrcps.sim.simulation import Simulation
from mrcps.sim.tracefile import decode_list, header, step_line
from mrcps.trace import StepRecord

__all__ = ["frame_from_trace", "frame_of", "frame_of_list", "header_of"]


def header_of(sim: Simulation | None, source: str, steps: int | None = None) -> dict[str, Any]:
    """The trace header of ``sim`` (``None``: an unknown system) and where the frames come from."""
    if sim is None:
        return {"source": source, "scenario": None, "robots": None, "metrics": []}
    return {**header(sim, steps), "source": source}


def frame_of(sim: Simulation, record: StepRecord) -> dict[str, Any]:
    """The frame of step ``record.step``, taken right after ``sim`` ran it."""
    return step_line(sim, record)


def frame_from_trace(line: Mapping[str, Any], sim: Simulation | None = None) -> dict[str, Any]:
    """The frame of a trace step line; a line of the unversioned trace gets the versioned ``world`` and,
    with ``sim``, its messages decoded as ``list``."""
    frame = dict(line)
    if "list" not in frame:
        messages = list(frame.get("messages", []))
        frame["list"] = decode_list(sim, messages) if sim is not None else [_raw(m) for m in messages]
    world = frame.get("world")
    if isinstance(world, dict) and "robots" not in world:
        robots = [
            {"robot": int(j), "x": xy[0], "y": xy[1], "heading": None}
            for j, xy in sorted(world.items(), key=lambda kv: int(kv[0]))
        ]
        frame["world"] = {"robots": robots, "occupants": [], "locks": []}
    return frame


def _raw(message: str) -> dict[str, Any]:
    return {"message": message, "segment": "?", "robot": None, "kind": None, "payload": message, "meaning": ""}


def frame_of_list(step: int, messages: Sequence[str], sim: Simulation | None) -> dict[str, Any]:
    """The frame of a bare list, decoded as ``sim``'s system's messages (``None``: raw bits)."""
    ordered = sorted(messages)
    return {
        "step": step,
        "messages": ordered,
        "fired": [],
        "dropped": [],
        "external": [],
        "list": decode_list(sim, ordered) if sim is not None else [_raw(m) for m in ordered],
        "world": {"robots": [], "occupants": [], "locks": []},
        "metrics": {},
    }

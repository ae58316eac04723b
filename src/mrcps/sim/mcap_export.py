"""A run as an MCAP file for Foxglove: ``mrcps export TRACE --mcap OUT.mcap`` and ``mrcps sim --mcap OUT.mcap``.

Drawn from the trace's lines (:mod:`mrcps.sim.tracefile`), so a run and its export of the
trace give the same file. JSON message encoding; every step ``t`` is one message on each topic,
logged at ``t × 100 ms`` (:data:`STEP_NS`; the paper gives a step no duration):

==============  ======================  ===================================================
topic           schema                  what
==============  ======================  ===================================================
``/scene``      ``foxglove.SceneUpdate`` the arena (quadrant grid, the quadrants each lock
                                        holder holds, tinted in its colour), one entity per
                                        robot (disc, heading arrow, vision cone, label) and
                                        per occupant (a disc in its kind's colour)
``/list``       ``mrcps.MessageList``   the list by segment, each message with its meaning
``/robots``     ``mrcps.Robots``        each robot's motion, fired productions, commands,
                                        refusals
``/events``     ``mrcps.Events``        lock protocol messages and events (rats, Clyde,
                                        collisions)
``/metrics``    ``mrcps.Metrics``       the run's totals so far, numbers only: Foxglove's
                                        Plot panel charts ``/metrics.payoff`` and the rest
==============  ======================  ===================================================

``foxglove.SceneUpdate``'s JSON Schema is Foxglove's own, shipped unchanged in
``mrcps/sim/foxglove/`` (from ``foxglove/schemas``, ``schemas/jsonschema/SceneUpdate.json``,
MIT licence beside it); the ``mrcps.*`` schemas are ours, below. The trace's header is the
file's ``mrcps-trace`` metadata record. Needs the ``viz`` extra (``pip install 'mrcps[viz]'``).
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Iterable
from functools import cache
from importlib import resources
from pathlib import Path
from types import TracebackType
from typing import IO, Any

from mrcps.errors import ConfigError

__all__ = ["STEP_NS", "TOPICS", "McapExport", "export_trace", "require_mcap"]

#: the log time of one step, in nanoseconds
STEP_NS = 100_000_000
#: topic → schema name
TOPICS = {
    "/scene": "foxglove.SceneUpdate",
    "/list": "mrcps.MessageList",
    "/robots": "mrcps.Robots",
    "/events": "mrcps.Events",
    "/metrics": "mrcps.Metrics",
}
_OWN_SCHEMAS: dict[str, dict[str, Any]] = {
    "mrcps.MessageList": {
        "title": "mrcps.MessageList",
        "description": "The shared message list of one step, by segment",
        "type": "object",
        "properties": {
            "step": {"type": "integer"},
            "count": {"type": "integer"},
            "segments": {
                "type": "array",
                "items": {
                    "type": "object",
                    "properties": {
                        "segment": {"type": "string"},
                        "messages": {
                            "type": "array",
                            "items": {
                                "type": "object",
                                "properties": {"message": {"type": "string"}, "meaning": {"type": "string"}},
                            },
                        },
                    },
                },
            },
            "dropped": {"type": "array", "items": {"type": "string"}},
        },
    },
    "mrcps.Robots": {
        "title": "mrcps.Robots",
        "description": "What every robot did in one step",
        "type": "object",
        "properties": {
            "step": {"type": "integer"},
            "robots": {
                "type": "array",
                "items": {
                    "type": "object",
                    "properties": {
                        "robot": {"type": "integer"},
                        "name": {"type": "string"},
                        "motion": {"type": "string"},
                        "heading": {"type": "number"},
                        "fired": {"type": "array", "items": {"type": "string"}},
                        "commands": {"type": "array", "items": {"type": "string"}},
                        "refused": {"type": "array", "items": {"type": "string"}},
                        "conflicts_lost": {"type": "array", "items": {"type": "string"}},
                    },
                },
            },
        },
    },
    "mrcps.Events": {
        "title": "mrcps.Events",
        "description": "The lock protocol's messages and the events of one step",
        "type": "object",
        "properties": {
            "step": {"type": "integer"},
            "lock_events": {"type": "array", "items": {"type": "object"}},
            "events": {"type": "array", "items": {"type": "object"}},
        },
    },
    "mrcps.Metrics": {
        "title": "mrcps.Metrics",
        "description": "The run's metric totals after one step (numbers, for the Plot panel)",
        "type": "object",
        "properties": {"step": {"type": "integer"}},
        "additionalProperties": {"type": "number"},
    },
}
_KIND_RGB = {"human": (40, 90, 200), "duck": (230, 190, 20), "rat": (120, 70, 30), "elephant": (120, 120, 120)}
_ROBOT_RGB = [(220, 40, 40), (30, 160, 60), (150, 40, 200), (240, 120, 0), (0, 160, 170), (200, 0, 120)]
_ZERO = {"sec": 0, "nsec": 0}
_IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
#: segments of the vision cone's fan
_FAN = 8


@cache
def schema_text(name: str) -> str:
    """The JSON Schema of a topic's schema ``name`` (Foxglove's, byte for byte, or ours)."""
    if name == "foxglove.SceneUpdate":
        return resources.files("mrcps.sim").joinpath("foxglove/SceneUpdate.json").read_text(encoding="utf-8")
    return json.dumps(_OWN_SCHEMAS[name], indent=2)


def require_mcap() -> Any:
    """The mcap library's ``Writer`` class.

    Raises:
        ConfigError: the mcap library is not installed (one line naming the ``viz`` extra).
    """
    try:
        from mcap.writer import Writer
    except ImportError:
        raise ConfigError("MCAP export needs the mcap library: pip install 'mrcps[viz]'") from None
    return Writer


def _colour(rgb: tuple[int, int, int], a: float = 1.0) -> dict[str, float]:
    return {"r": rgb[0] / 255, "g": rgb[1] / 255, "b": rgb[2] / 255, "a": a}


def _robot_rgb(j: int) -> tuple[int, int, int]:
    return _ROBOT_RGB[(j - 1) % len(_ROBOT_RGB)]


def _pose(x: float, y: float, z: float = 0.0, heading: float | None = None) -> dict[str, Any]:
    if heading is None:
        q = _IDENTITY
    else:
        h = math.radians(heading) / 2
        q = {"x": 0.0, "y": 0.0, "z": math.sin(h), "w": math.cos(h)}
    return {"position": {"x": x, "y": y, "z": z}, "orientation": q}


def _cylinder(x: float, y: float, d: float, height: float, colour: dict[str, float]) -> dict[str, Any]:
    size = {"x": d, "y": d, "z": height}
    return {"pose": _pose(x, y, height / 2), "size": size, "bottom_scale": 1.0, "top_scale": 1.0, "color": colour}


def _arrow(x: float, y: float, heading: float, radius: float) -> dict[str, Any]:
    return {
        "pose": _pose(x, y, 1.1, heading),
        "shaft_length": 2 * radius,
        "shaft_diameter": radius / 3,
        "head_length": radius,
        "head_diameter": radius,
        "color": _colour((0, 0, 0)),
    }


def _text(x: float, y: float, text: str, colour: dict[str, float]) -> dict[str, Any]:
    pose = _pose(x, y, 3.0)
    return {"pose": pose, "billboard": True, "font_size": 12.0, "scale_invariant": True, "color": colour, "text": text}


def _entity(t: dict[str, int], eid: str, **parts: Any) -> dict[str, Any]:
    entity: dict[str, Any] = {
        "timestamp": t,
        "frame_id": "arena",
        "id": eid,
        "lifetime": _ZERO,
        "frame_locked": False,
        "metadata": [],
        "arrows": [],
        "cubes": [],
        "spheres": [],
        "cylinders": [],
        "lines": [],
        "triangles": [],
        "texts": [],
        "models": [],
    }
    entity.update(parts)
    return entity


class McapExport:
    """Writes a run's trace lines to an MCAP file (a context manager: the file is finished on exit).

    Args:
        path: the ``.mcap`` file.
        head: the trace's header line.

    Raises:
        ConfigError: the mcap library is missing, or the file cannot be written.
    """

    def __init__(self, path: str | Path, head: dict[str, Any]) -> None:
        writer = require_mcap()
        self.head = head
        try:
            self._file: IO[bytes] = Path(path).open("wb")  # noqa: SIM115 (closed by close(), a context manager's exit)
        except OSError as exc:
            raise ConfigError(f"--mcap: cannot write {path}: {exc.strerror}") from None
        self._writer = writer(self._file)
        self._writer.start(profile="", library="mrcps")
        self._writer.add_metadata("mrcps-trace", {k: json.dumps(v) for k, v in head.items()})
        self._channels = {}
        for topic, name in TOPICS.items():
            sid = self._writer.register_schema(name=name, encoding="jsonschema", data=schema_text(name).encode())
            self._channels[topic] = self._writer.register_channel(topic=topic, message_encoding="json", schema_id=sid)
        self._cone = self._cone_points()
        self._grid = self._grid_points()
        self._occupant = self._occupant_templates()
        # constant point lists are written once as text and put in place of their marks
        self._cone_text = json.dumps(self._cone, separators=(",", ":"))
        self._grid_text = json.dumps(self._grid, separators=(",", ":"))
        self.steps = 0

    def __enter__(self) -> McapExport:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:  # fmt: skip
        self.close()

    def close(self) -> None:
        """Finish the file (its summary and index)."""
        if not self._file.closed:
            self._writer.finish()
            self._file.close()

    def _cone_points(self) -> list[dict[str, float]]:
        """The vision cone's triangles in the robot's frame (x along the heading)."""
        arena = self.head["arena"]
        r, half = arena["vision_range"], math.radians(arena["cone_half_angle"])
        angles = [-half + 2 * half * k / _FAN for k in range(_FAN + 1)]
        points = []
        for a, b in itertools.pairwise(angles):
            points += [{"x": 0.0, "y": 0.0, "z": 0.0}]
            points += [{"x": r * math.cos(a), "y": r * math.sin(a), "z": 0.0}]
            points += [{"x": r * math.cos(b), "y": r * math.sin(b), "z": 0.0}]
        return points

    def _grid_points(self) -> list[dict[str, float]]:
        arena = self.head["arena"]
        w, h = arena["width"], arena["height"]
        gx, gy = arena["grid"]
        pts = []
        for i in range(gx + 1):
            pts += [{"x": i * w / gx, "y": 0.0, "z": 0.0}, {"x": i * w / gx, "y": h, "z": 0.0}]
        for i in range(gy + 1):
            pts += [{"x": 0.0, "y": i * h / gy, "z": 0.0}, {"x": w, "y": i * h / gy, "z": 0.0}]
        return pts

    def scene(self, line: dict[str, Any]) -> dict[str, Any]:
        """The ``foxglove.SceneUpdate`` of one step line."""
        out: dict[str, Any] = json.loads(self.scene_json(line))
        return out

    def scene_json(self, line: dict[str, Any]) -> str:
        """The ``foxglove.SceneUpdate`` of one step line, as JSON text.

        The occupants' entities (21,504 at 1,024 robots) are written from one template per kind,
        with only their id and position filled in: the same JSON as ``json.dumps`` of the entity.
        """
        head = self._scene(line)
        t = json.dumps(head["entities"][0]["timestamp"], separators=(",", ":"))
        occupants = ",".join(
            self._occupant[kind] % (t, i, x, y) for i, (kind, x, y, _h) in enumerate(line["world"]["occupants"])
        )
        text = json.dumps(head, separators=(",", ":"))
        text = text.replace('"@CONE@"', self._cone_text).replace('"@GRID@"', self._grid_text)
        return text[:-2] + ("," + occupants if occupants else "") + "]}"

    def _occupant_templates(self) -> dict[str, str]:
        """Per kind, an occupant's entity as JSON text with ``%s`` (timestamp), ``%d`` (id), ``%r`` (x, y) holes."""
        out = {}
        for kind, radius in self.head["arena"]["occupant_radius"].items():
            disc = _cylinder(0.0, 0.0, 2 * radius, 0.6, _colour(_KIND_RGB[kind]))
            disc["pose"]["position"] |= {"x": "@X@", "y": "@Y@"}
            entity = _entity({"sec": 0, "nsec": 0}, "occupant/@I@", cylinders=[disc])
            entity["timestamp"] = "@T@"
            entity["metadata"] = [{"key": "kind", "value": kind}]
            text = json.dumps(entity, separators=(",", ":")).replace("%", "%%")
            for hole, fill in (('"@T@"', "%s"), ("@I@", "%d"), ('"@X@"', "%r"), ('"@Y@"', "%r")):
                text = text.replace(hole, fill)
            out[kind] = text
        return out

    def _scene(self, line: dict[str, Any]) -> dict[str, Any]:
        """The arena's and the robots' entities (the occupants' are added as text)."""
        step = line["step"]
        t = {"sec": step * STEP_NS // 1_000_000_000, "nsec": step * STEP_NS % 1_000_000_000}
        arena, world, names = self.head["arena"], line["world"], self.head["names"]
        w, h = arena["width"], arena["height"]
        gx, gy = arena["grid"]
        held = [
            {
                "pose": _pose(((q % gx) + 0.5) * w / gx, ((q // gx) + 0.5) * h / gy, -0.05),
                "size": {"x": w / gx, "y": h / gy, "z": 0.1},
                "color": _colour(_robot_rgb(holder), 0.18),
            }
            for q, holder in enumerate(world["locks"])
            if holder
        ]
        grid = {"type": 2, "pose": _pose(0.0, 0.0), "thickness": 0.3, "scale_invariant": False}
        grid |= {"points": "@GRID@", "color": _colour((150, 150, 150)), "colors": [], "indices": []}
        quadrants = [{"key": "quadrants", "value": str(arena["quadrants"])}]
        locks = [{"key": f"quadrant {q}", "value": f"robot {r}"} for q, r in enumerate(world["locks"]) if r]
        entities = [_entity(t, "arena", lines=[grid], cubes=held, metadata=quadrants + locks)]
        radius, robots = arena["robot_radius"], line.get("robots", {})
        for r in world["robots"]:
            j, rgb, x, y = r["robot"], _robot_rgb(r["robot"]), r["x"], r["y"]
            label = f"{j} {names[j - 1]}: {r['motion']}" + (f" {', '.join(r['commands'])}" if r["commands"] else "")
            fired = robots.get(str(j), {}).get("fired", [])
            cone = {"pose": _pose(x, y, 0.0, r["heading"]), "points": "@CONE@", "color": _colour(rgb, 0.12)}
            entities.append(
                _entity(
                    t,
                    f"robot/{j}",
                    cylinders=[_cylinder(x, y, 2 * radius, 1.0, _colour(rgb))],
                    arrows=[_arrow(x, y, r["heading"], radius)],
                    triangles=[{**cone, "colors": [], "indices": []}],
                    texts=[_text(x, y, label, _colour(rgb))],
                    metadata=[{"key": "motion", "value": r["motion"]}, {"key": "fired", "value": ", ".join(fired)}],
                )
            )
        return {"deletions": [], "entities": entities}

    def messages(self, line: dict[str, Any]) -> dict[str, dict[str, Any]]:
        """Topic → message of one step line, but ``/scene`` (:meth:`scene_json`)."""
        step = line["step"]
        segments: dict[str, list[dict[str, str]]] = {}
        for d in line["list"]:
            segments.setdefault(d["segment"], []).append({"message": d["message"], "meaning": d["meaning"]})
        robots = line.get("robots", {})
        return {
            "/list": {
                "step": step,
                "count": len(line["messages"]),
                "segments": [{"segment": s, "messages": m} for s, m in segments.items()],
                "dropped": line["dropped"],
            },
            "/robots": {
                "step": step,
                "robots": [
                    {
                        "robot": r["robot"],
                        "name": self.head["names"][r["robot"] - 1],
                        "motion": r["motion"],
                        "heading": r["heading"],
                        "fired": robots.get(str(r["robot"]), {}).get("fired", []),
                        "commands": r["commands"],
                        "refused": [f"{x['command']}: {x['reason']}" for x in r["refused"]],
                        "conflicts_lost": r["conflicts_lost"],
                    }
                    for r in line["world"]["robots"]
                ],
            },
            "/events": {"step": step, "lock_events": line["lock_events"], "events": line["events"]},
            "/metrics": {"step": step, **line["metrics"]},
        }

    def add(self, line: dict[str, Any]) -> None:
        """Write one step line's messages."""
        at = line["step"] * STEP_NS
        texts = {"/scene": self.scene_json(line)}
        texts |= {topic: json.dumps(m, separators=(",", ":")) for topic, m in self.messages(line).items()}
        for topic, text in texts.items():
            data = text.encode()
            self._writer.add_message(
                self._channels[topic], log_time=at, data=data, publish_time=at, sequence=line["step"]
            )
        self.steps += 1


def export_trace(head: dict[str, Any], lines: Iterable[dict[str, Any]], path: str | Path) -> int:
    """Write a trace's lines to ``path`` as MCAP; return the number of steps written.

    Raises:
        ConfigError: the mcap library is missing, or the file cannot be written.
    """
    with McapExport(path, head) as out:
        for line in lines:
            out.add(line)
        return out.steps

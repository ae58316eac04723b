"""Checkpoints of a distributed run: versioned JSON that names data only and can run no code.

A checkpoint is one UTF-8 JSON object (README, "Distributed runtime", "Checkpoints"):

.. code-block:: text

    {"format": "mrcps-checkpoint", "version": 3,
     "sha256": hex digest of the canonical JSON of "body",
     "body": {"scenario": name, "scenario_sha256": digest of the scenario's system and world,
              "seed": S, "step": t, "list": [bits…], "absent": [[step, robot, reason]…],
              "sim": {field: value…}}}

``sim`` holds exactly the simulation's state that changes during a run (:func:`sim_state`
lists it): random generators (``bit_generator.state``), the arenas' arrays, the robots' states,
the lock table, the metrics, the step, the payoffs. Arrays are ``{"dtype", "shape", "data"}``
with ``dtype`` one of ``bool``, ``int8``, ``int64``, ``float64``. Nothing in it grows with the
step (the trajectory snapshots kept for plots are not saved: a resumed run's plot starts at the
resume). ``--resume`` rebuilds the simulation from the scenario and seed, then writes these
fields back, each checked against the fresh simulation's (type, dtype, shape), so a file from
another scenario, another version, or edited or corrupted, is refused with one clear line.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from mrcps.errors import CheckpointError
from mrcps.mrc.robot import RobotState
from mrcps.sim.scenario import Scenario
from mrcps.sim.simulation import Simulation
from mrcps.sim.world import Occupant

__all__ = ["FORMAT", "VERSION", "CheckpointError", "read_checkpoint", "restore_sim", "sim_state", "write_checkpoint"]

FORMAT = "mrcps-checkpoint"
VERSION = 3
_DTYPES = {"bool": np.bool_, "int8": np.int8, "int64": np.int64, "float64": np.float64}
_MAX_BYTES = 256 << 20


# --- values -----------------------------------------------------------------------------------


def _array(a: np.ndarray) -> dict[str, Any]:
    name = str(a.dtype)
    if name not in _DTYPES:
        raise TypeError(f"cannot checkpoint an array of {name}")
    return {"dtype": name, "shape": list(a.shape), "data": a.ravel().tolist()}


def _from_array(value: Any, like: np.ndarray, where: str, *, fixed_shape: bool = True) -> np.ndarray:
    if not isinstance(value, dict) or set(value) != {"dtype", "shape", "data"}:
        raise CheckpointError(f"{where}: expected an array object {{dtype, shape, data}}")
    if value["dtype"] != str(like.dtype):
        raise CheckpointError(f"{where}: dtype {value['dtype']!r}, expected {like.dtype}")
    shape = value["shape"]
    if not isinstance(shape, list) or not all(type(s) is int and s >= 0 for s in shape):
        raise CheckpointError(f"{where}: bad shape")
    if len(shape) != like.ndim or (fixed_shape and tuple(shape) != like.shape):
        raise CheckpointError(f"{where}: shape {shape}, expected {list(like.shape)}")
    data = value["data"]
    if not isinstance(data, list) or len(data) != math.prod(shape):
        raise CheckpointError(f"{where}: {len(data) if isinstance(data, list) else 'no'} values for shape {shape}")
    kinds = {"b": (bool,), "i": (int,), "f": (int, float)}[like.dtype.kind]
    if not all(type(v) in kinds for v in data):
        raise CheckpointError(f"{where}: values must be {kinds[-1].__name__}s")
    try:
        return np.array(data, dtype=like.dtype).reshape(shape)
    except (OverflowError, ValueError):
        raise CheckpointError(f"{where}: values out of range for {like.dtype}") from None


def _rng(g: np.random.Generator) -> dict[str, Any]:
    return dict(g.bit_generator.state)


def _set_rng(g: np.random.Generator, value: Any, where: str) -> None:
    if not isinstance(value, dict) or value.get("bit_generator") != g.bit_generator.state["bit_generator"]:
        raise CheckpointError(f"{where}: not a {g.bit_generator.state['bit_generator']} generator state")
    try:
        g.bit_generator.state = value
    except (TypeError, ValueError, KeyError, OverflowError) as exc:
        raise CheckpointError(f"{where}: bad generator state ({exc.__class__.__name__})") from None


def _plain(value: Any, like: Any, where: str) -> Any:
    """``value`` if it has the JSON type of ``like`` (ints for ints, numbers for floats, …)."""
    if like is None or value is None:
        if value is not None and like is not None:
            raise CheckpointError(f"{where}: expected null")
        return value
    if isinstance(like, bool):
        ok = type(value) is bool
    elif isinstance(like, int):
        ok = type(value) is int
    elif isinstance(like, float):
        ok = type(value) in (int, float) and math.isfinite(value)
        value = float(value) if ok else value
    elif isinstance(like, str):
        ok = isinstance(value, str)
    else:
        ok = False
    if not ok:
        raise CheckpointError(f"{where}: expected a {type(like).__name__}, got {type(value).__name__}")
    return value


# --- the simulation's state --------------------------------------------------------------------

_STATE_TYPES: dict[str, type | tuple[type, ...]] = {
    "heading": (int, float),
    "course": (int, float),
    "coupled": bool,
    "motion": (str, type(None)),
    "holding": (dict, type(None)),  # {"occupant": i}: the occupant held
    "executed": (int, type(None)),
}


def sim_state(sim: Simulation) -> dict[str, Any]:
    """The simulation's state that changes during a run, as JSON-able data.

    What it reads: ``rng``, ``ctrl_rng``, ``step_index``, ``collisions_total``, ``payoff``,
    ``last_payoff``, ``_total``, ``_contact``, ``_colliding``, ``_blocked``, ``_fresh``, ``_need``,
    ``_left`` (the lock protocol's pending notices), ``_scanned`` (robots whose SCAN takes the next image);
    ``physics.occupants`` (``kind``, ``x``, ``y``, ``heading``, ``radius``, ``version``);
    ``physics.bodies`` (``x``, ``y``, ``version``); ``locks`` (``holder``, ``granted_at``,
    ``pending``, ``grants``); ``metrics.counts``; ``mrc.rng`` and every ``mrc.robots[j].state``.
    """
    occ, bodies = sim.physics.occupants, sim.physics.bodies
    state: dict[str, Any] = {
        "rng": _rng(sim.rng),
        "ctrl_rng": _rng(sim.ctrl_rng),
        "mrc_rng": _rng(sim.mrc.rng),
        "step_index": sim.step_index,
        "collisions_total": sim.collisions_total,
        "payoff": list(sim.payoff),
        "last_payoff": list(sim.last_payoff),
        "total": _array(np.asarray(sim._total, dtype=np.float64)),
        "contact": _array(sim._contact),
        "colliding": _array(sim._colliding),
        "blocked": [[j, sorted(q)] for j, q in sorted(sim._blocked.items())],
        "fresh": _array(sim._fresh),
        "need": _array(sim._need),
        "left": _array(sim._left),
        "scanned": sorted(set(sim._scanned)),
        "occupants": {
            "kind": _array(occ.kind),
            "x": _array(occ.x),
            "y": _array(occ.y),
            "heading": _array(occ.heading),
            "radius": _array(np.asarray(occ.radius, dtype=np.float64)),
            "version": occ.version,
        },
        "bodies": {"x": _array(bodies.x), "y": _array(bodies.y), "version": bodies.version},
        "metrics": _array(sim.metrics.counts),
        "robots": [],
        "locks": None,
    }
    for robot in sim.mrc.robots:
        fields = {f.name: getattr(robot.state, f.name) for f in dataclasses.fields(robot.state)}
        held = fields["holding"]
        if held is not None:
            if not isinstance(held, Occupant) or held.group is not sim.physics.occupants:
                raise TypeError(f"cannot checkpoint robot {robot.index} holding {held!r}")
            fields["holding"] = {"occupant": held.id}
        for name, value in fields.items():
            if not isinstance(value, _STATE_TYPES.get(name, ())):
                raise TypeError(f"cannot checkpoint robot {robot.index}'s {name} = {value!r}")
        state["robots"].append(fields)
    if sim.locks is not None:
        locks = sim.locks
        state["locks"] = {
            "holder": _array(locks.holder),
            "granted_at": _array(locks.granted_at),
            "grants": locks.grants,
            "pending": [[r.robot, sorted(r.quadrants), r.since, r.renewed] for r in locks.pending],
        }
    return state


def restore_sim(sim: Simulation, state: Any) -> None:
    """Write :func:`sim_state`'s data back into a fresh simulation of the same scenario and seed.

    Raises:
        CheckpointError: a field is missing or has another type, dtype or shape than the fresh one's.
    """
    if not isinstance(state, dict):
        raise CheckpointError("sim: expected an object")

    def get(obj: Any, key: str, where: str) -> Any:
        if not isinstance(obj, dict) or key not in obj:
            raise CheckpointError(f"{where}: missing {key!r}")
        return obj[key]

    _set_rng(sim.rng, get(state, "rng", "sim"), "sim.rng")
    _set_rng(sim.ctrl_rng, get(state, "ctrl_rng", "sim"), "sim.ctrl_rng")
    _set_rng(sim.mrc.rng, get(state, "mrc_rng", "sim"), "sim.mrc_rng")
    sim.step_index = _plain(get(state, "step_index", "sim"), 0, "sim.step_index")
    sim.collisions_total = _plain(get(state, "collisions_total", "sim"), 0, "sim.collisions_total")
    for name in ("payoff", "last_payoff"):
        values = get(state, name, "sim")
        if not isinstance(values, list) or len(values) != sim.n:
            raise CheckpointError(f"sim.{name}: expected {sim.n} numbers")
        setattr(sim, name, [_plain(v, 0.0, f"sim.{name}") for v in values])
    sim._total = _from_array(get(state, "total", "sim"), np.asarray(sim._total, dtype=np.float64), "sim.total")
    sim._contact = _from_array(get(state, "contact", "sim"), sim._contact, "sim.contact")
    sim._colliding = _from_array(get(state, "colliding", "sim"), sim._colliding, "sim.colliding", fixed_shape=False)
    sim._fresh = _from_array(get(state, "fresh", "sim"), sim._fresh, "sim.fresh")
    sim._need = _from_array(get(state, "need", "sim"), sim._need, "sim.need", fixed_shape=False)
    sim._left = _from_array(get(state, "left", "sim"), sim._left, "sim.left", fixed_shape=False)
    scanned = get(state, "scanned", "sim")
    if not isinstance(scanned, list):
        raise CheckpointError("sim.scanned: expected a list of robot indices")
    sim._scanned = [_plain(j, 0, "sim.scanned") for j in scanned]
    blocked = get(state, "blocked", "sim")
    if not isinstance(blocked, list):
        raise CheckpointError("sim.blocked: expected a list")
    sim._blocked = {}
    for entry in blocked:
        if not (isinstance(entry, list) and len(entry) == 2 and type(entry[0]) is int and isinstance(entry[1], list)):
            raise CheckpointError("sim.blocked: expected [robot, [quadrants…]] entries")
        sim._blocked[entry[0]] = frozenset(_plain(q, 0, "sim.blocked") for q in entry[1])
    occ, o = sim.physics.occupants, get(state, "occupants", "sim")
    for name in ("kind", "x", "y", "heading", "radius"):
        setattr(occ, name, _from_array(get(o, name, "sim.occupants"), getattr(occ, name), f"sim.occupants.{name}"))
    occ.version = _plain(get(o, "version", "sim.occupants"), 0, "sim.occupants.version")
    bodies, b = sim.physics.bodies, get(state, "bodies", "sim")
    bodies.x = _from_array(get(b, "x", "sim.bodies"), bodies.x, "sim.bodies.x")
    bodies.y = _from_array(get(b, "y", "sim.bodies"), bodies.y, "sim.bodies.y")
    bodies.version = _plain(get(b, "version", "sim.bodies"), 0, "sim.bodies.version")
    sim.metrics.counts = _from_array(get(state, "metrics", "sim"), sim.metrics.counts, "sim.metrics")
    robots = get(state, "robots", "sim")
    if not isinstance(robots, list) or len(robots) != sim.n:
        raise CheckpointError(f"sim.robots: expected {sim.n} robot states")
    for robot, fields in zip(sim.mrc.robots, robots, strict=True):
        where = f"sim.robots[{robot.index}]"
        if not isinstance(fields, dict) or set(fields) != set(_STATE_TYPES):
            raise CheckpointError(f"{where}: expected the fields {', '.join(_STATE_TYPES)}")
        for name, value in fields.items():
            if (type(value) is bool) != (name == "coupled") or not isinstance(value, _STATE_TYPES[name]):
                raise CheckpointError(f"{where}.{name}: wrong type {type(value).__name__}")
        values = dict(fields)
        values["heading"], values["course"] = float(fields["heading"]), float(fields["course"])
        held = fields["holding"]
        if held is not None:
            i = held.get("occupant") if set(held) == {"occupant"} else None
            if type(i) is not int or not 0 <= i < len(sim.physics.occupants):
                raise CheckpointError(f'{where}.holding: expected {{"occupant": index}}')
            values["holding"] = sim.physics.occupants[i]
        robot.state = RobotState(**values)
    _restore_locks(sim, get(state, "locks", "sim"))
    sim.physics._grids.clear()  # caches: rebuilt from the restored arrays
    sim.physics._pairs = None
    sim._image = sim._single = sim._log = None


def _restore_locks(sim: Simulation, value: Any) -> None:
    locks = sim.locks
    if locks is None or value is None:
        if (locks is None) != (value is None):
            raise CheckpointError("sim.locks: the scenario's locks and the checkpoint's differ")
        return
    from mrcps.sim.locks import Request

    if not isinstance(value, dict):
        raise CheckpointError("sim.locks: expected an object")
    for name in ("holder", "granted_at"):
        if name not in value:
            raise CheckpointError(f"sim.locks: missing {name!r}")
        setattr(locks, name, _from_array(value[name], getattr(locks, name), f"sim.locks.{name}"))
    locks.grants = _plain(value.get("grants"), 0, "sim.locks.grants")
    pending = value.get("pending")
    if not isinstance(pending, list):
        raise CheckpointError("sim.locks.pending: expected a list")
    out = []
    for r in pending:
        if not (isinstance(r, list) and len(r) == 4 and isinstance(r[1], list)):
            raise CheckpointError("sim.locks.pending: expected [robot, [quadrants…], since, renewed] entries")
        robot, since, renewed = (_plain(v, 0, "sim.locks.pending") for v in (r[0], r[2], r[3]))
        out.append(Request(robot, frozenset(_plain(q, 0, "sim.locks.pending") for q in r[1]), since, renewed))
    locks.pending = out


# --- files -------------------------------------------------------------------------------------


def _canonical(obj: Any) -> bytes:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False).encode("utf-8")


def scenario_digest(scenario: Scenario) -> str:
    """A digest of what a run depends on: the scenario's world, system and programs."""
    text = repr((scenario.world, scenario.system))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def write_checkpoint(
    path: Path, *, sim: Simulation, step: int, messages: list[str], absent: list[tuple[int, int, str]]
) -> None:
    """Write a checkpoint atomically (a temporary file, then renamed over the old one)."""
    body = {
        "scenario": sim.scenario.name,
        "scenario_sha256": scenario_digest(sim.scenario),
        "seed": sim.seed,
        "step": step,
        "list": list(messages),
        "absent": [[s, k, why] for s, k, why in absent],
        "sim": sim_state(sim),
    }
    data = {"format": FORMAT, "version": VERSION, "sha256": hashlib.sha256(_canonical(body)).hexdigest(), "body": body}
    tmp = path.with_name(path.name + ".tmp")
    # no fsync: the rename is atomic against a crash of the process, which is what a resume is
    # for; syncing every step would cost more than the step (milliseconds on a shared disk)
    tmp.write_bytes(_canonical(data))
    os.replace(tmp, path)


def read_checkpoint(path: Path, scenario: Scenario) -> tuple[Simulation, int, list[str], list[tuple[int, int, str]]]:
    """The simulation, step, list and absences a checkpoint holds, for ``scenario``.

    Raises:
        CheckpointError: one line naming the file and what is wrong.
    """
    try:
        return _read(path, scenario)
    except CheckpointError as exc:
        raise CheckpointError(f"--resume {path}: {exc}") from None


def _read(path: Path, scenario: Scenario) -> tuple[Simulation, int, list[str], list[tuple[int, int, str]]]:
    try:
        raw = path.read_bytes() if path.stat().st_size <= _MAX_BYTES else None
    except OSError as exc:
        raise CheckpointError(f"cannot read: {exc.strerror}") from None
    if raw is None:
        raise CheckpointError(f"over {_MAX_BYTES >> 20} MiB: not a checkpoint")
    try:
        data = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):
        raise CheckpointError("not a JSON checkpoint (corrupt, or an old pickle checkpoint)") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CheckpointError("not an mrcps checkpoint")
    if data.get("version") != VERSION:
        raise CheckpointError(f"checkpoint version {data.get('version')!r}; this mrcps reads version {VERSION}")
    body = data.get("body")
    if not isinstance(body, dict) or not isinstance(data.get("sha256"), str):
        raise CheckpointError("no body or checksum")
    try:
        digest = hashlib.sha256(_canonical(body)).hexdigest()
    except ValueError:
        digest = ""
    if digest != data["sha256"]:
        raise CheckpointError("checksum mismatch: the file was edited or corrupted")
    if body.get("scenario_sha256") != scenario_digest(scenario):
        raise CheckpointError(f"written for another scenario ({body.get('scenario')!r}) or other programs")
    seed, step, messages, absent = body.get("seed"), body.get("step"), body.get("list"), body.get("absent")
    if type(seed) is not int or type(step) is not int or step < 0:
        raise CheckpointError("seed and step must be integers")
    try:
        sim = Simulation(scenario, seed=seed)
    except (ValueError, TypeError):
        raise CheckpointError(f"seed {seed} is not usable") from None
    width = sim.layout.width
    if not isinstance(messages, list) or not all(
        isinstance(m, str) and len(m) == width and not set(m) - {"0", "1"} for m in messages
    ):
        raise CheckpointError(f"list: expected {width}-bit messages")
    if not isinstance(absent, list) or not all(
        isinstance(a, list) and len(a) == 3 and type(a[0]) is int and type(a[1]) is int and isinstance(a[2], str)
        for a in absent
    ):
        raise CheckpointError("absent: expected [step, robot, reason] entries")
    sim.mrc.reset([int(m, 2) for m in messages])  # the list first: placing it interprets its commands,
    restore_sim(sim, body.get("sim"))  # which the restored state then overwrites
    if sim.step_index != step:
        raise CheckpointError(f"step {step} differs from the simulation's step {sim.step_index}")
    sim.mrc.step_index = step
    return sim, step, list(messages), [(a[0], a[1], a[2]) for a in absent]

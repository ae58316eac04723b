"""The simulation's state in a checkpoint: what changes during a run, as JSON data, checked on the way back.

:func:`sim_state` reads it; :func:`restore_sim` writes it back into a fresh simulation of the
same scenario and seed, after checking every field against that fresh simulation: its type,
dtype and shape, and its range, so that a checkpoint that is well signed but inconsistent
(written by a buggy or a hostile hand) cannot crash or corrupt the resumed run. The ranges:

* numbers are finite; steps within ``0..step`` (the checkpoint's step, at most
  :data:`~mrcps.limits.MAX_STEP`); counts (metrics, collisions, grants) within
  ``0..(step + 1) × (capacity + robots + occupants)``: no step counts more events than that;
  payoffs within that many times the payoff function's weights;
* positions inside the arena, headings and courses in ``[0, 360]``;
* the occupants' kinds and radii are the scenario's (they never change during a run);
* robots are ``1..r``, quadrants ``0..q-1``, a lock holder ``0..r``; a robot holds a small
  occupant (a duck or a rat) that no other robot holds; ``motion`` is ``null``, ``"move"`` or
  ``"fast"``; ``executed`` is ``null`` or a subroutine ``1..N`` of its robot;
* random generator states are PCG64 states: ``state`` and ``inc`` below 2¹²⁸, ``has_uint32``
  0 or 1, ``uinteger`` below 2³².

Every refusal is a :class:`~mrcps.errors.CheckpointError` of one line naming the field.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from mrcps.errors import CheckpointError
from mrcps.limits import MAX_CAPACITY, MAX_STEP
from mrcps.mrc.robot import RobotState
from mrcps.sim.simulation import Simulation
from mrcps.sim.world import FEATURES, KINDS, Occupant

__all__ = ["restore_sim", "sim_state"]

_DTYPES = {"bool": np.bool_, "int8": np.int8, "int64": np.int64, "float64": np.float64}
_MOTIONS = (None, "move", "fast")
_SMALL = frozenset(i for i, k in enumerate(KINDS) if FEATURES[k][0] == 1)  # what an arm can hold
_VERSION_MAX = 2**63 - 1  # the arrays' change counters: only compared for staleness


def _show(value: Any) -> str:
    """A value for an error line, cut short (a checkpoint may hold a 100 kB string)."""
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


# --- values -----------------------------------------------------------------------------------


def _array(a: np.ndarray) -> dict[str, Any]:
    name = str(a.dtype)
    if name not in _DTYPES:
        raise TypeError(f"cannot checkpoint an array of {name}")
    return {"dtype": name, "shape": list(a.shape), "data": a.ravel().tolist()}


def _from_array(
    value: Any,
    like: np.ndarray,
    where: str,
    *,
    fixed_shape: bool = True,
    lo: float | None = None,
    hi: float | None = None,
    rows: int | None = None,
) -> np.ndarray:
    """``value`` as an array of ``like``'s dtype (and shape, with ``fixed_shape``), every value in
    ``lo..hi`` (floats finite), at most ``rows`` rows."""
    if not isinstance(value, dict) or set(value) != {"dtype", "shape", "data"}:
        raise CheckpointError(f"{where}: expected an array object {{dtype, shape, data}}")
    if value["dtype"] != str(like.dtype):
        raise CheckpointError(f"{where}: dtype {_show(value['dtype'])}, expected {like.dtype}")
    shape = value["shape"]
    if not isinstance(shape, list) or not all(type(s) is int and 0 <= s <= MAX_CAPACITY for s in shape):
        raise CheckpointError(f"{where}: bad shape")
    if len(shape) != like.ndim or (fixed_shape and tuple(shape) != like.shape):
        raise CheckpointError(f"{where}: shape {shape}, expected {list(like.shape)}")
    if not fixed_shape and (shape[1:] != list(like.shape[1:]) or (rows is not None and shape[0] > rows)):
        raise CheckpointError(f"{where}: shape {shape}, expected at most {rows} rows of {list(like.shape[1:])}")
    data = value["data"]
    if not isinstance(data, list) or len(data) != math.prod(shape):
        raise CheckpointError(f"{where}: {len(data) if isinstance(data, list) else 'no'} values for shape {shape}")
    kinds = {"b": (bool,), "i": (int,), "f": (int, float)}[like.dtype.kind]
    if not all(type(v) in kinds for v in data):
        raise CheckpointError(f"{where}: values must be {kinds[-1].__name__}s")
    if like.dtype.kind != "b":
        low = -math.inf if lo is None else lo
        high = math.inf if hi is None else hi
        for i, v in enumerate(data):
            if not (low <= v <= high) or (like.dtype.kind == "f" and not math.isfinite(v)):
                span = f"{_show(lo)}..{_show(hi)}" if lo is not None and hi is not None else "finite"
                raise CheckpointError(f"{where}[{i}]: {_show(v)} is outside {span}")
    try:
        return np.array(data, dtype=like.dtype).reshape(shape)
    except (OverflowError, ValueError):
        raise CheckpointError(f"{where}: values out of range for {like.dtype}") from None


def _int(value: Any, where: str, lo: int, hi: int) -> int:
    """``value`` if it is an integer (not a bool) in ``lo..hi``."""
    if type(value) is not int:
        raise CheckpointError(f"{where}: expected an integer, got {type(value).__name__}")
    if not lo <= value <= hi:
        raise CheckpointError(f"{where}: {_show(value)} is outside {lo:,}..{hi:,}")
    return value


def _num(value: Any, where: str, lo: float, hi: float) -> float:
    """``value`` as a float if it is a finite number (not a bool) in ``lo..hi``."""
    if type(value) not in (int, float):
        raise CheckpointError(f"{where}: expected a number, got {type(value).__name__}")
    if not (math.isfinite(value) and lo <= value <= hi):
        raise CheckpointError(f"{where}: {_show(value)} is outside {lo:g}..{hi:g}")
    return float(value)


def _list(value: Any, where: str, most: int, what: str) -> list[Any]:
    if not isinstance(value, list):
        raise CheckpointError(f"{where}: expected a list of {what}")
    if len(value) > most:
        raise CheckpointError(f"{where}: {len(value):,} entries, at most {most:,}")
    return value


def _distinct(values: list[int], where: str) -> list[int]:
    if len(set(values)) != len(values):
        raise CheckpointError(f"{where}: entries repeat")
    return values


def _rng(g: np.random.Generator) -> dict[str, Any]:
    return dict(g.bit_generator.state)


def _set_rng(g: np.random.Generator, value: Any, where: str) -> None:
    """A PCG64 state: exactly its keys, every number in its range."""
    name = g.bit_generator.state["bit_generator"]
    if not isinstance(value, dict) or value.get("bit_generator") != name:
        raise CheckpointError(f"{where}: not a {name} generator state")
    if set(value) != {"bit_generator", "state", "has_uint32", "uinteger"}:
        raise CheckpointError(f"{where}: expected the keys bit_generator, state, has_uint32, uinteger")
    inner = value["state"]
    if not isinstance(inner, dict) or set(inner) != {"state", "inc"}:
        raise CheckpointError(f"{where}.state: expected the keys state, inc")
    for key in ("state", "inc"):
        _int(inner[key], f"{where}.state.{key}", 0, 2**128 - 1)
    _int(value["has_uint32"], f"{where}.has_uint32", 0, 1)
    _int(value["uinteger"], f"{where}.uinteger", 0, 2**32 - 1)
    try:
        g.bit_generator.state = value
    except (TypeError, ValueError, KeyError, OverflowError) as exc:
        raise CheckpointError(f"{where}: bad generator state ({exc.__class__.__name__})") from None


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


def _get(obj: Any, key: str, where: str) -> Any:
    if not isinstance(obj, dict) or key not in obj:
        raise CheckpointError(f"{where}: missing {key!r}")
    return obj[key]


class _Bounds:
    """The ranges a simulation of ``step`` steps can reach (the module docstring lists them)."""

    def __init__(self, sim: Simulation, step: int) -> None:
        self.step, self.n, self.quadrants = step, sim.n, sim.cfg.quadrants
        capacity = sim.mrc.capacity if sim.mrc.capacity is not None else MAX_CAPACITY
        self.count = (step + 1) * (capacity + sim.n + len(sim.physics.occupants))
        weights = float(np.abs(sim.scenario.payoff.vector).sum())
        self.payoff = self.count * max(weights, 1.0)
        self.width, self.height = sim.cfg.width, sim.cfg.height


def restore_sim(sim: Simulation, state: Any, step: int | None = None) -> None:
    """Write :func:`sim_state`'s data back into a fresh simulation of the same scenario and seed.

    Args:
        sim: a fresh simulation of the checkpoint's scenario and seed.
        state: the data.
        step: the checkpoint's step (default: the data's ``step_index``); every value is checked
            against what ``step`` steps can reach.

    Raises:
        CheckpointError: a field is missing, has another type, dtype or shape than the fresh
            one's, or a value out of range (one line naming the field).
    """
    if not isinstance(state, dict):
        raise CheckpointError("sim: expected an object")
    steps = _int(_get(state, "step_index", "sim"), "sim.step_index", 0, MAX_STEP)
    if step is not None and steps != step:
        raise CheckpointError(f"step {step} differs from the simulation's step {steps}")
    b = _Bounds(sim, steps)
    n, q = b.n, b.quadrants
    _set_rng(sim.rng, _get(state, "rng", "sim"), "sim.rng")
    _set_rng(sim.ctrl_rng, _get(state, "ctrl_rng", "sim"), "sim.ctrl_rng")
    _set_rng(sim.mrc.rng, _get(state, "mrc_rng", "sim"), "sim.mrc_rng")
    sim.step_index = steps
    sim.collisions_total = _int(_get(state, "collisions_total", "sim"), "sim.collisions_total", 0, b.count * n)
    total = _from_array(
        _get(state, "total", "sim"), np.asarray(sim._total, dtype=np.float64), "sim.total", lo=-b.payoff, hi=b.payoff
    )
    for name in ("payoff", "last_payoff"):
        values = _get(state, name, "sim")
        if not isinstance(values, list) or len(values) != n:
            raise CheckpointError(f"sim.{name}: expected {n} numbers")
        setattr(sim, name, [_num(v, f"sim.{name}[{j}]", -b.payoff, b.payoff) for j, v in enumerate(values, 1)])
    if sim.payoff != total.tolist():
        raise CheckpointError("sim.payoff: differs from sim.total (each robot's payoff so far)")
    sim._total = total
    sim._contact = _from_array(_get(state, "contact", "sim"), sim._contact, "sim.contact")
    colliding = _from_array(
        _get(state, "colliding", "sim"),
        sim._colliding,
        "sim.colliding",
        fixed_shape=False,
        lo=0,
        hi=n * n - 1,
        rows=n * n,
    )
    if (np.diff(colliding) <= 0).any():
        raise CheckpointError("sim.colliding: expected increasing pair codes")
    sim._colliding = colliding
    sim._fresh = _from_array(_get(state, "fresh", "sim"), sim._fresh, "sim.fresh")
    for name in ("need", "left"):
        pairs = _from_array(
            _get(state, name, "sim"), getattr(sim, f"_{name}"), f"sim.{name}", fixed_shape=False, rows=n * q
        )
        if len(pairs) and not ((pairs[:, 0] >= 1).all() and (pairs[:, 0] <= n).all()):
            raise CheckpointError(f"sim.{name}: a robot outside 1..{n}")
        if len(pairs) and not ((pairs[:, 1] >= 0).all() and (pairs[:, 1] < q).all()):
            raise CheckpointError(f"sim.{name}: a quadrant outside 0..{q - 1}")
        setattr(sim, f"_{name}", pairs)
    scanned = _list(_get(state, "scanned", "sim"), "sim.scanned", n, "robots")
    sim._scanned = _distinct([_int(j, "sim.scanned", 1, n) for j in scanned], "sim.scanned")
    sim._blocked = {}
    for entry in _list(_get(state, "blocked", "sim"), "sim.blocked", n, "[robot, [quadrants…]] entries"):
        if not (isinstance(entry, list) and len(entry) == 2 and isinstance(entry[1], list)):
            raise CheckpointError("sim.blocked: expected [robot, [quadrants…]] entries")
        j = _int(entry[0], "sim.blocked", 1, n)
        if j in sim._blocked:
            raise CheckpointError(f"sim.blocked: robot {j} repeats")
        qs = _list(entry[1], f"sim.blocked[{j}]", q, "quadrants")
        sim._blocked[j] = frozenset(_int(x, f"sim.blocked[{j}]", 0, q - 1) for x in qs)
    _restore_occupants(sim, _get(state, "occupants", "sim"))
    bodies, bo = sim.physics.bodies, _get(state, "bodies", "sim")
    bodies.x = _from_array(_get(bo, "x", "sim.bodies"), bodies.x, "sim.bodies.x", lo=0.0, hi=b.width)
    bodies.y = _from_array(_get(bo, "y", "sim.bodies"), bodies.y, "sim.bodies.y", lo=0.0, hi=b.height)
    bodies.version = _int(_get(bo, "version", "sim.bodies"), "sim.bodies.version", 0, _VERSION_MAX)
    metrics = _get(state, "metrics", "sim")
    sim.metrics.counts = _from_array(metrics, sim.metrics.counts, "sim.metrics", lo=0, hi=b.count)
    _restore_robots(sim, _get(state, "robots", "sim"))
    _restore_locks(sim, _get(state, "locks", "sim"), b)
    sim.physics._grids.clear()  # caches: rebuilt from the restored arrays
    sim.physics._pairs = None
    sim._image = sim._single = sim._log = None


def _restore_occupants(sim: Simulation, o: Any) -> None:
    occ, cfg = sim.physics.occupants, sim.cfg
    for name in ("kind", "radius"):  # fixed by the scenario: checked, never written
        value = _from_array(_get(o, name, "sim.occupants"), np.asarray(getattr(occ, name)), f"sim.occupants.{name}")
        if not np.array_equal(value, getattr(occ, name)):
            raise CheckpointError(f"sim.occupants.{name}: differs from the scenario's (occupants keep their kinds)")
    occ.x = _from_array(_get(o, "x", "sim.occupants"), occ.x, "sim.occupants.x", lo=0.0, hi=cfg.width)
    occ.y = _from_array(_get(o, "y", "sim.occupants"), occ.y, "sim.occupants.y", lo=0.0, hi=cfg.height)
    occ.heading = _from_array(
        _get(o, "heading", "sim.occupants"), occ.heading, "sim.occupants.heading", lo=0.0, hi=360.0
    )
    occ.version = _int(_get(o, "version", "sim.occupants"), "sim.occupants.version", 0, _VERSION_MAX)


def _restore_robots(sim: Simulation, robots: Any) -> None:
    occupants = sim.physics.occupants
    if not isinstance(robots, list) or len(robots) != sim.n:
        raise CheckpointError(f"sim.robots: expected {sim.n} robot states")
    held_by: dict[int, int] = {}
    for robot, fields in zip(sim.mrc.robots, robots, strict=True):
        where = f"sim.robots[{robot.index}]"
        if not isinstance(fields, dict) or set(fields) != set(_STATE_TYPES):
            raise CheckpointError(f"{where}: expected the fields {', '.join(_STATE_TYPES)}")
        for name, value in fields.items():
            if (type(value) is bool) != (name == "coupled") or not isinstance(value, _STATE_TYPES[name]):
                raise CheckpointError(f"{where}.{name}: wrong type {type(value).__name__}")
        values = dict(fields)
        for name in ("heading", "course"):
            values[name] = _num(fields[name], f"{where}.{name}", 0.0, 360.0)
        if fields["motion"] not in _MOTIONS:
            raise CheckpointError(f"{where}.motion: {_show(fields['motion'])} is not null, 'move' or 'fast'")
        if fields["executed"] is not None:
            _int(fields["executed"], f"{where}.executed", 1, max(robot.subroutines, 1))
        held = fields["holding"]
        if held is not None:
            i = held.get("occupant") if set(held) == {"occupant"} else None
            if type(i) is not int or not 0 <= i < len(occupants):
                raise CheckpointError(
                    f'{where}.holding: expected {{"occupant": index}} with an index of 0..{len(occupants) - 1}'
                )
            if int(occupants.kind[i]) not in _SMALL:
                raise CheckpointError(
                    f"{where}.holding: occupant {i} ({KINDS[int(occupants.kind[i])]}) is not small (a duck or a rat)"
                )
            if i in held_by:
                raise CheckpointError(f"{where}.holding: occupant {i} is held by robot {held_by[i]} too")
            held_by[i] = robot.index
            values["holding"] = occupants[i]
        robot.state = RobotState(**values)


def _restore_locks(sim: Simulation, value: Any, b: _Bounds) -> None:
    locks = sim.locks
    if locks is None or value is None:
        if (locks is None) != (value is None):
            raise CheckpointError("sim.locks: the scenario's locks and the checkpoint's differ")
        return
    from mrcps.sim.locks import Request

    n, q = b.n, b.quadrants
    if not isinstance(value, dict) or set(value) != {"holder", "granted_at", "grants", "pending"}:
        raise CheckpointError("sim.locks: expected an object {holder, granted_at, grants, pending}")
    locks.holder = _from_array(value["holder"], locks.holder, "sim.locks.holder", lo=0, hi=n)
    granted = _from_array(value["granted_at"], locks.granted_at, "sim.locks.granted_at", lo=locks.ENTERED, hi=b.step)
    if ((granted < 0) & (granted != locks.ENTERED)).any():
        raise CheckpointError(f"sim.locks.granted_at: expected steps 0..{b.step:,} or {locks.ENTERED:,} (entered)")
    locks.granted_at = granted
    locks.grants = _int(value["grants"], "sim.locks.grants", 0, b.count * q)
    out, robots = [], set()
    for r in _list(value["pending"], "sim.locks.pending", n, "requests"):
        if not (isinstance(r, list) and len(r) == 4 and isinstance(r[1], list)):
            raise CheckpointError("sim.locks.pending: expected [robot, [quadrants…], since, renewed] entries")
        robot = _int(r[0], "sim.locks.pending: robot", 1, n)
        if robot in robots:
            raise CheckpointError(f"sim.locks.pending: robot {robot} requests twice")
        robots.add(robot)
        since = _int(r[2], "sim.locks.pending: since", 0, b.step)
        renewed = _int(r[3], "sim.locks.pending: renewed", since, b.step)
        qs = _list(r[1], "sim.locks.pending: quadrants", q, "quadrants")
        out.append(
            Request(robot, frozenset(_int(x, "sim.locks.pending: quadrant", 0, q - 1) for x in qs), since, renewed)
        )
    locks.pending = out

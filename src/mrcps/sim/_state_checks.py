"""The value checks of the world's parts' ``restore`` (internal): a checkpoint's data, checked on the way back.

Every part of the simulated world (:class:`~mrcps.sim.motion.Physics`,
:class:`~mrcps.sim.camera.Cameras`, :class:`~mrcps.sim.lock_supervisor.LockSupervisor`,
:class:`~mrcps.sim.scoring.Scoring`; the robots' state models are the multi-robot system's,
:mod:`mrcps.mrc.snapshot`) writes its state as JSON data
(:func:`array_data`, :func:`rng_data`) and checks each field on the way back against its own
fresh value: its type, dtype and shape, and its range, so that a checkpoint that is well signed
but inconsistent (written by a buggy or a hostile hand) cannot crash or corrupt the resumed run.
The ranges (:class:`Bounds`):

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

Every refusal is a :class:`~mrcps.errors.CheckpointError` of one line naming the field. The
checks the multi-robot system's own state needs too (a number, a generator state) are
:mod:`mrcps.mrc._state_data`'s, re-exported here.

Examples:
    >>> import numpy as np
    >>> from_array(array_data(np.arange(3)), np.zeros(3, dtype=np.int64), "sim.x", lo=0, hi=5).tolist()
    [0, 1, 2]
    >>> check_int(7, "sim.step_index", 0, 5)
    Traceback (most recent call last):
    ...
    mrcps.errors.CheckpointError: sim.step_index: 7 is outside 0..5
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from mrcps.errors import CheckpointError
from mrcps.limits import MAX_CAPACITY, MAX_STEP
from mrcps.mrc._state_data import check_int, check_num, field, rng_data, set_rng, show

__all__ = [
    "LOOSE",
    "VERSION_MAX",
    "Bounds",
    "array_data",
    "check_int",
    "check_list",
    "check_num",
    "distinct",
    "field",
    "from_array",
    "pairs_of",
    "rng_data",
    "set_rng",
    "show",
]

_DTYPES = {"bool": np.bool_, "int8": np.int8, "int64": np.int64, "float64": np.float64}
#: the arrays' change counters: only compared for staleness
VERSION_MAX = 2**63 - 1


@dataclass(frozen=True)
class Bounds:
    """The ranges a simulation of ``step`` steps can reach (the module docstring lists them).

    Args:
        step: the checkpoint's step.
        count: the most events a count (a metric, collisions, grants) can hold after ``step`` steps.
        payoff: the largest payoff magnitude after ``step`` steps.
    """

    step: int
    count: int
    payoff: float

    @classmethod
    def of(cls, step: int, capacity: int | None, robots: int, occupants: int, weights: float) -> Bounds:
        """The bounds of ``step`` steps of a run with a list of ``capacity`` (``None``: unbounded),
        ``robots`` robots, ``occupants`` occupants and payoff weights of magnitude ``weights`` in all."""
        count = (step + 1) * ((capacity if capacity is not None else MAX_CAPACITY) + robots + occupants)
        return cls(step, count, count * max(weights, 1.0))


#: the bounds of any run (a part restored on its own, without its simulation's)
LOOSE = Bounds(MAX_STEP, 2**62, 1e300)


def array_data(a: np.ndarray) -> dict[str, Any]:
    """An array as JSON data: ``{dtype, shape, data}``.

    Raises:
        TypeError: an array of a dtype a checkpoint does not hold.
    """
    name = str(a.dtype)
    if name not in _DTYPES:
        raise TypeError(f"cannot checkpoint an array of {name}")
    return {"dtype": name, "shape": list(a.shape), "data": a.ravel().tolist()}


def from_array(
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
        raise CheckpointError(f"{where}: dtype {show(value['dtype'])}, expected {like.dtype}")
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
                span = f"{show(lo)}..{show(hi)}" if lo is not None and hi is not None else "finite"
                raise CheckpointError(f"{where}[{i}]: {show(v)} is outside {span}")
    try:
        return np.array(data, dtype=like.dtype).reshape(shape)
    except (OverflowError, ValueError):
        raise CheckpointError(f"{where}: values out of range for {like.dtype}") from None


def check_list(value: Any, where: str, most: int, what: str) -> list[Any]:
    """``value`` if it is a list of at most ``most`` entries (``what`` names them)."""
    if not isinstance(value, list):
        raise CheckpointError(f"{where}: expected a list of {what}")
    if len(value) > most:
        raise CheckpointError(f"{where}: {len(value):,} entries, at most {most:,}")
    return value


def distinct(values: list[int], where: str) -> list[int]:
    """``values`` if none repeats."""
    if len(set(values)) != len(values):
        raise CheckpointError(f"{where}: entries repeat")
    return values


def pairs_of(value: Any, like: np.ndarray, where: str, robots: int, quadrants: int) -> np.ndarray:
    """``(robot, quadrant)`` rows: at most ``robots × quadrants`` of them, robots ``1..robots``,
    quadrants ``0..quadrants-1``."""
    pairs = from_array(value, like, where, fixed_shape=False, rows=robots * quadrants)
    if len(pairs) and not ((pairs[:, 0] >= 1).all() and (pairs[:, 0] <= robots).all()):
        raise CheckpointError(f"{where}: a robot outside 1..{robots}")
    if len(pairs) and not ((pairs[:, 1] >= 0).all() and (pairs[:, 1] < quadrants).all()):
        raise CheckpointError(f"{where}: a quadrant outside 0..{quadrants - 1}")
    return pairs

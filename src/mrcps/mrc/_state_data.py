"""The value checks of a snapshot's data (internal): JSON data checked on the way back.

What every part that owns its state needs when it restores a snapshot, the multi-robot system
(:meth:`~mrcps.mrc.system.MRCSystem.restore`) and the simulated world's parts
(:mod:`mrcps.sim._state_checks`, which adds the world's arrays and ranges) alike: a field that
must be there, an integer or a number in its range, a random generator's state. Every refusal
is a :class:`~mrcps.errors.CheckpointError` of one line naming the field.

Examples:
    >>> check_num(400.0, "mrc.robots[1].heading", 0.0, 360.0)
    Traceback (most recent call last):
    ...
    mrcps.errors.CheckpointError: mrc.robots[1].heading: 400.0 is outside 0..360
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mrcps.errors import CheckpointError

__all__ = ["check_int", "check_num", "field", "rng_data", "set_rng", "show"]


def show(value: Any) -> str:
    """A value for an error line, cut short (a checkpoint may hold a 100 kB string)."""
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def field(obj: Any, key: str, where: str) -> Any:
    """``obj[key]``, if ``obj`` is an object that has it."""
    if not isinstance(obj, dict) or key not in obj:
        raise CheckpointError(f"{where}: missing {key!r}")
    return obj[key]


def check_int(value: Any, where: str, lo: int, hi: int) -> int:
    """``value`` if it is an integer (not a bool) in ``lo..hi``."""
    if type(value) is not int:
        raise CheckpointError(f"{where}: expected an integer, got {type(value).__name__}")
    if not lo <= value <= hi:
        raise CheckpointError(f"{where}: {show(value)} is outside {lo:,}..{hi:,}")
    return value


def check_num(value: Any, where: str, lo: float, hi: float) -> float:
    """``value`` as a float if it is a finite number (not a bool) in ``lo..hi``."""
    if type(value) not in (int, float):
        raise CheckpointError(f"{where}: expected a number, got {type(value).__name__}")
    if not (math.isfinite(value) and lo <= value <= hi):
        raise CheckpointError(f"{where}: {show(value)} is outside {lo:g}..{hi:g}")
    return float(value)


def rng_data(g: np.random.Generator) -> dict[str, Any]:
    """A generator's state as JSON data."""
    return dict(g.bit_generator.state)


def set_rng(g: np.random.Generator, value: Any, where: str) -> None:
    """Set ``g``'s state to ``value``, a PCG64 state: exactly its keys, every number in its range."""
    name = g.bit_generator.state["bit_generator"]
    if not isinstance(value, dict) or value.get("bit_generator") != name:
        raise CheckpointError(f"{where}: not a {name} generator state")
    if set(value) != {"bit_generator", "state", "has_uint32", "uinteger"}:
        raise CheckpointError(f"{where}: expected the keys bit_generator, state, has_uint32, uinteger")
    inner = value["state"]
    if not isinstance(inner, dict) or set(inner) != {"state", "inc"}:
        raise CheckpointError(f"{where}.state: expected the keys state, inc")
    for key in ("state", "inc"):
        check_int(inner[key], f"{where}.state.{key}", 0, 2**128 - 1)
    check_int(value["has_uint32"], f"{where}.has_uint32", 0, 1)
    check_int(value["uinteger"], f"{where}.uinteger", 0, 2**32 - 1)
    try:
        g.bit_generator.state = value
    except (TypeError, ValueError, KeyError, OverflowError) as exc:
        raise CheckpointError(f"{where}: bad generator state ({exc.__class__.__name__})") from None

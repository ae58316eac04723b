"""The robots' state models in a checkpoint (internal): each :class:`~mrcps.mrc.robot.RobotState` as JSON data.

A state is ``{heading, course, coupled, motion, holding, executed}``; ``holding`` is ``null`` or
``{"occupant": i}``, the occupant the arm holds. On the way back every field is checked
(:mod:`mrcps.sim._state_checks`): headings and courses in ``[0, 360]``, ``motion`` ``null``,
``"move"`` or ``"fast"``, ``executed`` ``null`` or a subroutine ``1..N`` of its robot, and a held
occupant small (a duck or a rat) and held by no other robot.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

from mrcps.errors import CheckpointError
from mrcps.mrc.robot import Robot, RobotState
from mrcps.sim._state_checks import check_int, check_num, show
from mrcps.sim.world import FEATURES, KINDS, Occupant, Occupants

__all__ = ["restore_states", "states_data"]

_MOTIONS = (None, "move", "fast")
_SMALL = frozenset(i for i, k in enumerate(KINDS) if FEATURES[k][0] == 1)  # what an arm can hold
_STATE_TYPES: dict[str, type | tuple[type, ...]] = {
    "heading": (int, float),
    "course": (int, float),
    "coupled": bool,
    "motion": (str, type(None)),
    "holding": (dict, type(None)),  # {"occupant": i}: the occupant held
    "executed": (int, type(None)),
}


def states_data(robots: Sequence[Robot], occupants: Occupants) -> list[dict[str, Any]]:
    """Every robot's state as JSON data.

    Raises:
        TypeError: a state that holds something a checkpoint cannot (not one of ``occupants``).
    """
    out = []
    for robot in robots:
        fields = {f.name: getattr(robot.state, f.name) for f in dataclasses.fields(robot.state)}
        held = fields["holding"]
        if held is not None:
            if not isinstance(held, Occupant) or held.group is not occupants:
                raise TypeError(f"cannot checkpoint robot {robot.index} holding {held!r}")
            fields["holding"] = {"occupant": held.id}
        for name, value in fields.items():
            if not isinstance(value, _STATE_TYPES.get(name, ())):
                raise TypeError(f"cannot checkpoint robot {robot.index}'s {name} = {value!r}")
        out.append(fields)
    return out


def restore_states(robots: Sequence[Robot], data: Any, occupants: Occupants) -> None:
    """Write :func:`states_data`'s data back into ``robots``' state models.

    Raises:
        CheckpointError: a state that is missing a field, has another type, or a value out of range.
    """
    if not isinstance(data, list) or len(data) != len(robots):
        raise CheckpointError(f"sim.robots: expected {len(robots)} robot states")
    held_by: dict[int, int] = {}
    for robot, fields in zip(robots, data, strict=True):
        where = f"sim.robots[{robot.index}]"
        if not isinstance(fields, dict) or set(fields) != set(_STATE_TYPES):
            raise CheckpointError(f"{where}: expected the fields {', '.join(_STATE_TYPES)}")
        for name, value in fields.items():
            if (type(value) is bool) != (name == "coupled") or not isinstance(value, _STATE_TYPES[name]):
                raise CheckpointError(f"{where}.{name}: wrong type {type(value).__name__}")
        values = dict(fields)
        for name in ("heading", "course"):
            values[name] = check_num(fields[name], f"{where}.{name}", 0.0, 360.0)
        if fields["motion"] not in _MOTIONS:
            raise CheckpointError(f"{where}.motion: {show(fields['motion'])} is not null, 'move' or 'fast'")
        if fields["executed"] is not None:
            check_int(fields["executed"], f"{where}.executed", 1, max(robot.subroutines, 1))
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

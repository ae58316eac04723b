"""The multi-robot system's state as JSON data: what :meth:`MRCSystem.snapshot
<mrcps.mrc.system.MRCSystem.snapshot>` writes and :meth:`~mrcps.mrc.system.MRCSystem.restore`
checks on the way back.

What changes during a run is the list (``list``, bit strings, ascending), the step
(``step``), the over-capacity selection's generator (``mrc_rng``) and every robot's state
(``robots``, robot ``k`` at index ``k - 1``). A state is ``{heading, course, coupled, motion,
holding, executed}``: headings and courses in ``[0, 360]``, ``motion`` ``null``, ``"move"`` or
``"fast"``, ``executed`` ``null`` or a subroutine ``1..N`` of its robot, ``holding`` ``null`` or
an object that names what the arm holds: the surroundings that gave it name it (a
:class:`Holding`; a simulation names its occupants). The productions and their strengths are
the system's configuration, not its state (learning changes them between runs).

Examples:
    >>> from mrcps.mrc.robot import Robot, RobotState
    >>> robots = [Robot(1, state=RobotState(heading=90.0))]
    >>> states_data(robots, NOTHING_HELD)
    [{'heading': 90.0, 'course': 0.0, 'coupled': True, 'motion': None, 'holding': None, 'executed': None}]
    >>> restore_states(robots, [{**states_data(robots, NOTHING_HELD)[0], "motion": "warp"}], NOTHING_HELD, "robots")
    Traceback (most recent call last):
    ...
    mrcps.errors.CheckpointError: robots[1].motion: 'warp' is not null, 'move' or 'fast'
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, Protocol

from mrcps.errors import CheckpointError
from mrcps.limits import MAX_STEP
from mrcps.mrc._state_data import check_int, check_num, field, rng_data, set_rng, show
from mrcps.mrc.robot import Robot, RobotState

if TYPE_CHECKING:
    from mrcps.mrc.system import MRCSystem

__all__ = [
    "KEYS",
    "NOTHING_HELD",
    "Holding",
    "check_list",
    "restore_states",
    "restore_system",
    "states_data",
    "system_data",
]

#: the snapshot's keys
KEYS = ("list", "step", "mrc_rng", "robots")

_MOTIONS = (None, "move", "fast")
_STATE_TYPES: dict[str, type | tuple[type, ...]] = {
    "heading": (int, float),
    "course": (int, float),
    "coupled": bool,
    "motion": (str, type(None)),
    "holding": (dict, type(None)),  # what the arm holds, as its surroundings name it
    "executed": (int, type(None)),
}


class Holding(Protocol):
    """How what the robots' arms hold is named in a snapshot: by the surroundings that gave it.

    One is used for one snapshot or one restore (it may remember what it has seen: who holds what).
    """

    def data(self, robot: int, held: object) -> dict[str, Any]:
        """``held`` (not ``None``), what robot ``robot`` (1…r) holds, as JSON data.

        Raises:
            TypeError: a thing these surroundings cannot name.
        """

    def held(self, robot: int, data: dict[str, Any], where: str) -> object:
        """What ``data`` (not ``None``) names, for robot ``robot`` (1…r).

        Raises:
            CheckpointError: ``data`` names nothing a robot can hold (one line naming ``where``).
        """


class _NothingHeld:
    """The surroundings where nothing is held (:class:`~mrcps.mrc.robot.Nothing`'s)."""

    def data(self, robot: int, held: object) -> dict[str, Any]:
        raise TypeError(f"cannot checkpoint robot {robot} holding {held!r}")

    def held(self, robot: int, data: dict[str, Any], where: str) -> object:
        raise CheckpointError(f"{where}: expected null (nothing can be held here)")


#: the :class:`Holding` of surroundings where nothing can be held
NOTHING_HELD: Holding = _NothingHeld()


def system_data(system: MRCSystem, holding: Holding) -> dict[str, Any]:
    """``system``'s state as JSON data (:data:`KEYS`).

    Raises:
        TypeError: a robot holds something ``holding`` cannot name.
    """
    return {
        "list": system.messages.bits(),
        "step": system.step_index,
        "mrc_rng": rng_data(system.rng),
        "robots": states_data(system.robots, holding),
    }


def restore_system(system: MRCSystem, data: Any, holding: Holding, where: Mapping[str, str] | None = None) -> None:
    """Write :func:`system_data`'s data back into ``system``: the list is placed as it was (its
    commands are not interpreted again: the robots' states are the data's), then the step.

    Args:
        system: the system (of the same configuration as the one the data is from).
        data: the data.
        holding: names what the robots' arms hold (one for this restore).
        where: each key's name in error lines, when another than the key (``sim.robots``).

    Raises:
        CheckpointError: a field missing, of another type or out of range (one line naming it).
    """
    names = {key: key for key in KEYS} | dict(where or {})
    if not isinstance(data, dict):
        raise CheckpointError("mrc: expected an object")
    step = check_int(field(data, "step", "mrc"), names["step"], 0, MAX_STEP)
    messages = check_list(field(data, "list", "mrc"), system.width, system.capacity, names["list"])
    set_rng(system.rng, field(data, "mrc_rng", "mrc"), names["mrc_rng"])
    restore_states(system.robots, field(data, "robots", "mrc"), holding, names["robots"])
    system.start(messages)  # within the capacity: nothing is selected, no number is drawn
    system.step_index = step


def check_list(messages: Any, width: int, capacity: int | None, where: str) -> list[int]:
    """A list's messages (bit strings) as ints, if they are a list of distinct ``width``-bit
    messages, at most ``capacity`` of them."""
    if not isinstance(messages, list):
        raise CheckpointError(f"{where}: expected {width}-bit messages")
    if capacity is not None and len(messages) > capacity:
        raise CheckpointError(f"{where}: {len(messages):,} messages, over the list's capacity of {capacity:,}")
    for i, m in enumerate(messages):
        if not (isinstance(m, str) and len(m) == width and not set(m) - {"0", "1"}):
            raise CheckpointError(f"{where}: message {i} is not a {width}-bit message (expected {width}-bit messages)")
    if len(set(messages)) != len(messages):
        raise CheckpointError(f"{where}: a message repeats (a list is a set)")
    return [int(m, 2) for m in messages]


def states_data(robots: Sequence[Robot], holding: Holding) -> list[dict[str, Any]]:
    """Every robot's state as JSON data.

    Raises:
        TypeError: a state that holds something a snapshot cannot (``holding`` cannot name it).
    """
    out = []
    for robot in robots:
        fields = {f.name: getattr(robot.state, f.name) for f in dataclasses.fields(robot.state)}
        if fields["holding"] is not None:
            fields["holding"] = holding.data(robot.index, fields["holding"])
        for name, value in fields.items():
            if not isinstance(value, _STATE_TYPES.get(name, ())):
                raise TypeError(f"cannot checkpoint robot {robot.index}'s {name} = {value!r}")
        out.append(fields)
    return out


def restore_states(robots: Sequence[Robot], data: Any, holding: Holding, where: str) -> None:
    """Write :func:`states_data`'s data back into ``robots``' state models.

    Args:
        robots: the robots.
        data: the data.
        holding: names what the arms hold (one for this restore).
        where: the data's name in error lines (``sim.robots``).

    Raises:
        CheckpointError: a state that is missing a field, has another type, or a value out of range.
    """
    if not isinstance(data, list) or len(data) != len(robots):
        raise CheckpointError(f"{where}: expected {len(robots)} robot states")
    for robot, fields in zip(robots, data, strict=True):
        at = f"{where}[{robot.index}]"
        if not isinstance(fields, dict) or set(fields) != set(_STATE_TYPES):
            raise CheckpointError(f"{at}: expected the fields {', '.join(_STATE_TYPES)}")
        for name, value in fields.items():
            if (type(value) is bool) != (name == "coupled") or not isinstance(value, _STATE_TYPES[name]):
                raise CheckpointError(f"{at}.{name}: wrong type {type(value).__name__}")
        values = dict(fields)
        for name in ("heading", "course"):
            values[name] = check_num(fields[name], f"{at}.{name}", 0.0, 360.0)
        if fields["motion"] not in _MOTIONS:
            raise CheckpointError(f"{at}.motion: {show(fields['motion'])} is not null, 'move' or 'fast'")
        if fields["executed"] is not None:
            check_int(fields["executed"], f"{at}.executed", 1, max(robot.subroutines, 1))
        if fields["holding"] is not None:
            values["holding"] = holding.held(robot.index, fields["holding"], f"{at}.holding")
        robot.state = RobotState(**values)

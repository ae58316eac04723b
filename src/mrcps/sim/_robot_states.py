"""What the robots' arms hold, in a checkpoint (internal): an occupant, named by its index.

The robots' states are the multi-robot system's (:mod:`mrcps.mrc.snapshot` writes and checks
them); what an arm holds is the world's: ``holding`` is ``null`` or ``{"occupant": i}``, and on
the way back the occupant must be one of the world's, small (a duck or a rat) and held by no
other robot (:class:`OccupantHolding`, the world's :class:`~mrcps.mrc.snapshot.Holding`).
"""

from __future__ import annotations

from typing import Any

from mrcps.errors import CheckpointError
from mrcps.sim.world import FEATURES, KINDS, Occupant, Occupants

__all__ = ["OccupantHolding"]

_SMALL = frozenset(i for i, k in enumerate(KINDS) if FEATURES[k][0] == 1)  # what an arm can hold


class OccupantHolding:
    """The occupants the robots' arms hold, named by index (one for one snapshot or restore).

    Args:
        occupants: the world's occupants.
    """

    def __init__(self, occupants: Occupants) -> None:
        self.occupants = occupants
        self._held_by: dict[int, int] = {}  # occupant → the robot holding it, in this restore

    def data(self, robot: int, held: object) -> dict[str, Any]:
        """``{"occupant": i}``.

        Raises:
            TypeError: ``held`` is not one of the world's occupants.
        """
        if not isinstance(held, Occupant) or held.group is not self.occupants:
            raise TypeError(f"cannot checkpoint robot {robot} holding {held!r}")
        return {"occupant": held.id}

    def held(self, robot: int, data: dict[str, Any], where: str) -> object:
        """The occupant ``{"occupant": i}`` names.

        Raises:
            CheckpointError: no such occupant, one that is not small, or one another robot holds.
        """
        occupants = self.occupants
        i = data.get("occupant") if set(data) == {"occupant"} else None
        if type(i) is not int or not 0 <= i < len(occupants):
            raise CheckpointError(f'{where}: expected {{"occupant": index}} with an index of 0..{len(occupants) - 1}')
        if int(occupants.kind[i]) not in _SMALL:
            raise CheckpointError(
                f"{where}: occupant {i} ({KINDS[int(occupants.kind[i])]}) is not small (a duck or a rat)"
            )
        if i in self._held_by:
            raise CheckpointError(f"{where}: occupant {i} is held by robot {self._held_by[i]} too")
        self._held_by[i] = robot
        return occupants[i]

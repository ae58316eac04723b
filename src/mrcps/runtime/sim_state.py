"""The simulation's state in a checkpoint: its parts' snapshots, as JSON data, checked on the way back.

Each part owns its state and its checks: the multi-robot system (its list, step, generator and
robots' states: :meth:`~mrcps.mrc.system.MRCSystem.snapshot`) and the world's parts
(:meth:`Simulation.snapshot <mrcps.sim.simulation.Simulation.snapshot>`,
:meth:`~mrcps.sim.simulation.Simulation.restore`; the value checks and their ranges:
:mod:`mrcps.sim._state_checks`). These two functions are what a checkpoint calls them by.
"""

from __future__ import annotations

from typing import Any

from mrcps.sim.simulation import Simulation

__all__ = ["restore_sim", "sim_state"]


def sim_state(sim: Simulation) -> dict[str, Any]:
    """The simulation's state that changes during a run, as JSON-able data (:meth:`Simulation.snapshot`)."""
    return sim.snapshot()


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
    sim.restore(state, step)

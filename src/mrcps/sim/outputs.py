"""Internal: what a run or a replay writes from its trace lines: ``--trace``, ``--render``, ``--plot``, ``--mcap``.

:class:`Outputs` builds each step line once (:func:`mrcps.sim.tracefile.step_line`) and gives it
to every output asked for, so ``mrcps sim`` and ``mrcps replay``/``mrcps export`` draw and export
the same lines with the same code: a replay's GIF and MCAP file are the run's byte for byte.
:func:`replay` is ``replay`` and ``export``: the outputs from a trace file alone. Paths are
checked, and the optional libraries found, before any work (:meth:`Outputs.check`).
"""

from __future__ import annotations

import json
from contextlib import ExitStack
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from mrcps.errors import ConfigError

if TYPE_CHECKING:
    from mrcps.sim.simulation import Simulation
    from mrcps.trace import StepRecord

__all__ = ["Outputs", "check_output", "replay"]


def check_output(path: str | None, option: str, suffixes: tuple[str, ...]) -> None:
    """Refuse, before any work, an output file of another type or in a directory that does not exist.

    Raises:
        ConfigError: naming the option, the path and what is wrong (a missing directory is never created).
    """
    if path is None:
        return
    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise ConfigError(f"{option}: cannot write {path}: expected a {' or '.join(suffixes)} file")
    if not p.parent.is_dir():
        raise ConfigError(f"{option}: cannot write {path}: the directory {str(p.parent)!r} does not exist")
    if p.is_dir():
        raise ConfigError(f"{option}: cannot write {path}: it is a directory")


class Outputs:
    """The outputs of one run or replay, fed trace lines.

    Args:
        render: the GIF (``--render``), or ``None``.
        plot: the trajectory plot (``--plot``: PNG, SVG or PDF), or ``None``.
        mcap: the MCAP file (``--mcap``), or ``None``.
        csv: write the plot's numbers beside it.
    """

    def __init__(
        self, render: str | None = None, plot: str | None = None, mcap: str | None = None, csv: bool = False
    ) -> None:
        self.render, self.plot, self.mcap, self.csv = render, plot, mcap, csv
        self.animator: Any = None
        self.trajectories: Any = None
        self.export: Any = None
        self.trace: TextIO | None = None
        self.head: dict[str, Any] = {}

    @classmethod
    def check(
        cls, render: str | None = None, plot: str | None = None, mcap: str | None = None, csv: bool = False
    ) -> Outputs:
        """The outputs asked for, their paths checked and their libraries found (before the run).

        Raises:
            ConfigError: a path that cannot be written, or a missing extra.
        """
        from mrcps.sim.figures import FORMATS

        check_output(render, "--render", (".gif",))
        check_output(plot, "--plot", FORMATS)
        check_output(mcap, "--mcap", (".mcap",))
        if render:
            from mrcps.sim.drawing import require_pil

            require_pil()
        if plot:
            from mrcps.sim.drawing import require_matplotlib

            require_matplotlib()
        if mcap:
            from mrcps.sim.mcap_export import require_mcap

            require_mcap()
        return cls(render, plot, mcap, csv)

    @property
    def wanted(self) -> bool:
        """Whether anything needs the step lines."""
        return bool(self.render or self.plot or self.mcap or self.trace)

    def open(self, head: dict[str, Any], stack: ExitStack, *, start: int = 0, end: int | None = None) -> None:
        """Start the outputs for a run (or a replay of steps ``start..end``) described by the header ``head``."""
        self.head = head
        last = head["steps"] if end is None else end
        if self.render:
            from mrcps.sim.render import Animator

            self.animator = Animator(every=max(1, (last - start) // 200), steps=head["steps"], start=start)
            self.animator.head = head
        if self.plot:
            from mrcps.sim.render import TrajectoryPlot

            self.trajectories = TrajectoryPlot()
            self.trajectories.head = head
        if self.mcap:
            from mrcps.sim.mcap_export import McapExport

            self.export = stack.enter_context(McapExport(self.mcap, head))

    def start(self, sim: Simulation, steps: int, trace: TextIO | None, stack: ExitStack) -> None:
        """Start the outputs of a run of ``sim``: the header goes first into ``trace``."""
        from mrcps.sim.tracefile import header

        head = header(sim, steps)
        self.trace = trace
        if trace is not None:
            trace.write(json.dumps(head) + "\n")
        self.open(head, stack)

    def step(self, sim: Simulation, record: StepRecord) -> None:
        """One step of a run: its line is built (once) and written and drawn."""
        if self.wanted:
            from mrcps.sim.tracefile import step_line

            line = step_line(sim, record)
            if self.trace is not None:
                try:
                    text = json.dumps(line, allow_nan=False)  # strict JSON: a trace line never holds NaN
                except ValueError:
                    raise ConfigError(
                        f"step {record.step}: the trace line holds a number that is not finite (NaN or infinity): "
                        "not written"
                    ) from None
                self.trace.write(text + "\n")
            self.add(line)

    def add(self, line: dict[str, Any], *, drawn: bool = True) -> None:
        """One step line (``drawn=False``: before a replayed window, it only feeds the animation's trails
        and events)."""
        if self.animator is not None:
            self.animator.add(line)
        if drawn and self.trajectories is not None:
            self.trajectories.add(line)
        if drawn and self.export is not None:
            self.export.add(line)

    def finish(self) -> None:
        """Write the pictures (the MCAP file is finished when its exit stack closes)."""
        if self.animator is not None:
            self.animator.save(self.render)
        if self.trajectories is not None:
            self.trajectories.save(self.plot, csv=self.csv)


def replay(trace: str | Path, outputs: Outputs, *, start: int = 0, end: int | None = None) -> dict[str, Any]:
    """Write ``outputs`` from the trace file ``trace`` alone, steps ``start..end``.

    Lines before ``start`` still feed the animation's trails and events, so a frame is the run's
    frame of that step. Returns ``{"trace", "from", "to", "wrote"}``.

    Raises:
        ConfigError: not a trace, a bad line, an empty window or an output that cannot be written.
    """
    from mrcps.sim.tracefile import read_trace

    if end is not None and end < start:
        raise ConfigError(f"--to {end} is before --from {start}")
    head, lines = read_trace(trace)
    first = last = None
    with ExitStack() as stack:
        outputs.open(head, stack, start=start, end=end)
        for line in lines:
            t = line["step"]
            if end is not None and t > end:
                break
            outputs.add(line, drawn=t >= start)
            if t >= start:
                first = t if first is None else first
                last = t
        if first is None:
            raise ConfigError(f"{trace}: no steps from {start} on")
        outputs.finish()
    wrote = [p for p in (outputs.render, outputs.plot, outputs.mcap) if p]
    return {"trace": str(trace), "from": first, "to": last, "wrote": wrote}

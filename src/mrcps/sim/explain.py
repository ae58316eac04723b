"""Explain a step of a simulated run: run the scenario to step ``t`` and ask :mod:`mrcps.analysis.explain`.

``mrcps explain SCENARIO --production LABEL --step T`` and ``--agenda T`` call these. A run is
reproducible (the same scenario and seed give the same trace), so running it again to step ``t``
shows what that step of any earlier run did.
"""

from __future__ import annotations

from typing import Any

from mrcps.analysis.explain import Agenda, Matches, agenda, matches
from mrcps.errors import ConfigError
from mrcps.sim.scenario import Scenario
from mrcps.sim.simulation import Simulation
from mrcps.trace import StepRecord

__all__ = ["explain_agenda", "explain_production", "resolve_label"]


def _run_to(
    scenario: Scenario, step: int, seed: int | None, overrides: dict[str, Any]
) -> tuple[Simulation, StepRecord, list[str]]:
    """The simulation right after step ``step``, that step's record, and list ``step - 1``."""
    if step < 1:
        raise ConfigError(
            f"step {step}: productions fire from step 1 on (step 0 is the initial list, posted by the world)"
        )
    sim = Simulation(scenario, seed=seed, **overrides)
    listed: list[str] = []
    last: StepRecord | None = None
    for record in sim.run(step):
        if record.step == step - 1:
            listed = record.messages
        last = record
    assert last is not None and last.step == step  # a simulation runs every step it is asked for
    return sim, last, listed


def resolve_label(labels: list[str], label: str) -> str:
    """``label`` itself, or the one ``ROBOT.label`` it names in a multi-robot set.

    Raises:
        ConfigError: no production has it, or several robots do (naming them).
    """
    if label in labels:
        return label
    hits = [x for x in labels if x.endswith("." + label)]
    if len(hits) == 1:
        return hits[0]
    if hits:
        raise ConfigError(f"--production {label!r} names a production of several robots: {', '.join(hits)}")
    raise ConfigError(f"--production: no production labelled {label!r}")


def explain_production(
    scenario: Scenario, label: str, step: int, *, seed: int | None = None, **overrides: Any
) -> tuple[Matches, bool]:
    """Production ``label``'s conditions against the list matched at ``step``, and whether the run fired it."""
    sim, record, listed = _run_to(scenario, step, seed, overrides)
    ps = sim.mrc.productions
    full = resolve_label([p.label for p in ps], label)
    m = matches(ps, full, listed, step)
    return m, full in record.fired


def explain_agenda(scenario: Scenario, step: int, *, seed: int | None = None, **overrides: Any) -> Agenda:
    """The agenda of ``step``: satisfied productions, candidates, and what capacity did to them."""
    sim, record, listed = _run_to(scenario, step, seed, overrides)
    return agenda(sim.mrc, record, listed)

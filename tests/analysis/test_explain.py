"""(matches) and (agenda): the explanation agrees with what the run's compiled matcher and selection did."""

from __future__ import annotations

import json

import pytest
from conftest import run_cli
from hypothesis import given

from mrcps.analysis.explain import agenda, format_agenda, format_matches, matches
from mrcps.cli import main
from mrcps.errors import ConfigError
from mrcps.matching import ReferenceMatcher
from mrcps.production import ProductionSet
from mrcps.sim.explain import explain_agenda, explain_production, resolve_label
from mrcps.sim.scenario import load_scenario
from mrcps.sim.simulation import Simulation
from mrcps.trace import StepRecord
from tests.conftest import systems


def _run(capacity: int | None, steps: int = 60) -> tuple[Simulation, list[StepRecord], list[object]]:
    """The clyde run, every record, and each step's agenda taken right after the step ran."""
    over = {} if capacity is None else {"capacity": capacity}
    sim = Simulation(load_scenario("clyde"), **over)
    records: list[StepRecord] = []
    agendas: list[object] = [None]
    for record in sim.run(steps):
        if records:
            agendas.append(agenda(sim.mrc, record, records[-1].messages))
        records.append(record)
    return sim, records, agendas


@given(systems(max_width=40))
def test_matches_agrees_with_the_reference_matcher(case: tuple[ProductionSet, list[str]]) -> None:
    ps, listed = case
    sat = set(ReferenceMatcher(ps).satisfied_ints([int(m, 2) for m in listed]))
    for i, p in enumerate(ps):
        m = matches(ps, p.label, listed, step=1)
        assert m.satisfied == (i in sat)
        for cond, c in zip(p.conditions, m.conditions, strict=True):
            assert set(c.messages) == {x for x in listed if cond.matches(x)}


def test_every_clyde_production_fires_exactly_when_its_conditions_match() -> None:
    sim, records, _ = _run(None)
    labels = [p.label for p in sim.mrc.productions]
    for t in range(1, len(records)):
        listed = records[t - 1].messages
        for label in labels:
            m = matches(sim.mrc.productions, label, listed, t)
            assert (m.satisfied and bool(listed)) == (label in records[t].fired), (t, label)
            text = format_matches(m)
            assert text.count("condition ") == len(m.conditions)
            assert ("does not fire" in text) == (label not in records[t].fired)


def test_the_agenda_says_which_messages_lost_to_capacity_and_why() -> None:
    _, records, agendas = _run(3)
    lost = 0
    for t in range(1, len(records)):
        a, r = agendas[t], records[t]
        assert a is not None and hasattr(a, "entries")
        assert [e.label for e in a.entries] == r.fired
        kept_ranks, dropped_ranks = [], []
        for e in a.entries:
            assert e.status == (
                "external" if e.message in r.external else "kept" if e.message in r.messages else "dropped"
            )
            if e.status == "dropped":
                assert e.message in r.dropped and e.reason.startswith("list full: capacity 3")
                assert "policy priority" in e.reason or "no place left" in e.reason
                dropped_ranks.append((-e.priority, -e.strength))
                lost += 1
            elif e.status == "kept":
                kept_ranks.append((-e.priority, -e.strength))
        # priority policy: no dropped candidate outranks a kept one
        assert not kept_ranks or not dropped_ranks or max(kept_ranks) <= min(dropped_ranks)
        assert len({e.message for e in a.entries}) == len(a.candidates)
    assert lost > 0  # capacity 3 does bite in these steps


def test_with_fair_shares_a_dropped_message_is_ranked_among_its_robot_s_candidates() -> None:
    sim = Simulation(load_scenario("fleet"), capacity=12)
    assert sim.mrc.fairness
    previous: list[str] = []
    reasons = []
    for record in sim.run(15):
        if record.step:
            a = agenda(sim.mrc, record, previous)
            assert {e.message for e in a.entries if e.status == "dropped"} <= set(record.dropped)
            reasons += [(e.robot, e.reason) for e in a.entries if e.status == "dropped"]
        previous = record.messages
    assert reasons and all(f"of robot {j}'s" in r or "no place left" in r for j, r in reasons)


def test_explain_runs_the_scenario_to_the_step() -> None:
    scenario = load_scenario("clyde")
    _, records, agendas = _run(3, steps=12)
    a = explain_agenda(scenario, 12, capacity=3)
    assert a.to_json() == agendas[12].to_json()  # type: ignore[union-attr]
    m, fired = explain_production(scenario, "chase_rats", 12, capacity=3)
    assert m.label == "clyde-bot.chase_rats" and fired == ("clyde-bot.chase_rats" in records[12].fired)
    with pytest.raises(ConfigError, match="step 0"):
        explain_agenda(scenario, 0)


def test_a_bare_label_names_its_robot_s_production_unless_several_robots_have_it() -> None:
    assert resolve_label(["a.go", "b.stop"], "go") == "a.go"
    with pytest.raises(ConfigError, match=r"several robots: a\.go, b\.go"):
        resolve_label(["a.go", "b.go"], "go")
    with pytest.raises(ConfigError, match="no production labelled 'x'"):
        resolve_label(["a.go"], "x")


def test_explain_cli_prints_matches_and_agenda(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["explain", "clyde", "--production", "align_on_rats", "--step", "5", "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["label"] == "clyde-bot.align_on_rats" and obj["fired"] == obj["satisfied"]
    assert [c["condition"] for c in obj["conditions"]] == ["10011*"]
    assert main(["explain", "clyde", "--agenda", "5", "--capacity", "3"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("step 5: policy priority, capacity 3") and "dropped: list full" in text
    assert format_agenda(explain_agenda(load_scenario("clyde"), 5, capacity=3)) == text


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--production", "chase_rats"], "give --production LABEL --step T, or --agenda T"),
        (["--agenda", "3", "--step", "3"], "give --production LABEL --step T, or --agenda T"),
        (["--agenda", "3", "--capacity", "0"], "--capacity: expected an integer >= 1"),
        (["--production", "nope", "--step", "3"], "no production labelled 'nope'"),
    ],
)
def test_explain_cli_refuses_bad_questions_in_one_line(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = run_cli(capsys, "explain", "clyde", *argv)
    assert code == 2
    assert message in err and err.count("\n") == 1

"""Bidding, the bucket brigade's conservation, the GA, covering, expert advice and payoff."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import CLYDE
from hypothesis import given
from hypothesis import strategies as st

from mrcps import Production, parse_rules
from mrcps.cli import main
from mrcps.learning.adaptive import AdaptiveSimulation, rules_of
from mrcps.learning.bidding import BidParams, bid, effective_bid, specificity
from mrcps.learning.ga import GAParams, Rule, breed, cover, crowding_victim
from mrcps.mrc.program import load_program, parse_program
from mrcps.selection import Candidate, select
from mrcps.sim.scenario import load_scenario
from mrcps.sim.simulation import METRICS, Simulation


@given(st.integers(1, 300), st.floats(0.0, 1e6), st.data())
def test_bid_stays_below_strength_at_any_width(width: int, strength: float, data: st.DataObject) -> None:
    pattern = data.draw(st.text("01*", min_size=width, max_size=width))
    p = Production.of([pattern], "0" * width)
    spec = specificity(p)
    assert 0.0 <= spec <= 1.0
    b = bid(strength, spec, BidParams())
    assert b <= strength * 0.1 * 0.375 + 1e-9 and (strength == 0 or b < strength)


def test_scs_defaults_and_formulas() -> None:
    params = BidParams()
    assert (params.c_bid, params.b1, params.b2, params.e1, params.e2) == (0.1, 0.25, 0.125, 0.25, 0.125)
    assert (params.bid_sigma, params.bid_tax, params.life_tax) == (0.075, 0.01, 0.0)
    assert bid(10.0, 1.0, params) == pytest.approx(0.1 * 0.375 * 10)
    assert effective_bid(10.0, 0.5, params) == pytest.approx(0.1 * (0.25 + 0.0625) * 10)
    rng = np.random.default_rng(0)
    noisy = [effective_bid(10.0, 0.5, params, rng) for _ in range(2000)]
    assert np.std(noisy) == pytest.approx(0.075, rel=0.1)


def test_bid_policy_keeps_the_highest_effective_bids() -> None:
    cands = [Candidate(m, 0, b, m) for m, b in [(1, 0.3), (2, 0.9), (3, 0.5), (4, 0.9)]]
    chosen = select([], cands, 2, "bid", np.random.default_rng(0))
    assert sorted(chosen.kept) == [2, 4] and sorted(chosen.dropped) == [1, 3] and not chosen.drew_random


@pytest.mark.parametrize("life_tax", [0.0, 0.005])
def test_bucket_brigade_conserves_strength(life_tax: float) -> None:
    run = AdaptiveSimulation(
        load_scenario("clyde"), seed=3, ga=GAParams(period=0), capacity=3, bids=BidParams(life_tax=life_tax)
    )
    for rules in run.rules:
        for r in rules:
            r.strength = 10.0
    before = run.total_strength()
    for _ in run.run(600):
        pass
    moved = run.payoff_assigned - run.taxed - run.to_environment + run.floored
    assert run.total_strength() - before == pytest.approx(moved, abs=1e-9)
    assert run.taxed > 0 and run.payoff_assigned != 0


def test_bucket_brigade_pays_suppliers() -> None:
    # a -> b chain: b is satisfied by a's message and pays a; a is satisfied by a camera message (paid to nobody)
    prog = parse_program("a: 0011* / 10100 strength=10\nb: 10100 / 10011 strength=10\n")
    sc = load_scenario("clyde").with_program(prog)
    run = AdaptiveSimulation(sc, seed=0, ga=GAParams(period=0))
    a, b = run.rules[0]
    for _ in run.run(1000):
        pass
    assert a.wins > 0 and b.wins > 0 and run.to_environment > 0


def test_ga_offspring_inherit_mean_strength_and_crowding_spares_protected() -> None:
    rng = np.random.default_rng(1)
    rules = [
        Rule(["0011*"], "10100", "a", 8.0),
        Rule(["00*0*"], "10001", "b", 4.0),
        Rule(["10100"], "10011", "expert", 0.1, protected=True, source="expert"),
    ]
    kids = breed(rules, GAParams(p_mutation=0.0), rng, 1)
    assert len(kids) == 2 and all(k.strength == pytest.approx(6.0) for k in kids)
    for k in kids:
        assert len(k.conditions[0]) == 5 and set(k.action) <= {"0", "1"}
    for _ in range(50):
        victim = crowding_victim(rules, kids[0], GAParams(), rng)
        assert victim is not None and not rules[victim].protected
    assert crowding_victim([rules[2]], kids[0], GAParams(), rng) is None


def test_covering_matches_the_uncovered_message() -> None:
    rng = np.random.default_rng(2)
    for n in range(30):
        r = cover("00110", ["10000", "10011"], 5.0, GAParams(), rng, n)
        pattern = r.conditions[0]
        assert all(p in ("*", m) for p, m in zip(pattern, "00110", strict=True)) and pattern[:2] == "00"
        assert r.action in ("10000", "10011") and r.strength == 5.0


@given(st.integers(0, 2**32 - 1), st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_the_ga_never_breeds_an_action_in_the_external_segment(seed: int, p_mut: float, p_uniform: float) -> None:
    rng = np.random.default_rng(seed)
    # parents in internal (01) and control (10): a one-point or uniform cross can put 0 and 0 together
    rules = [
        Rule(["00*1*"], "01000", "a", 10.0),
        Rule(["10000"], "10001", "b", 10.0),
        Rule(["0011*"], "10100", "c", 10.0),
        Rule(["01***"], "01110", "d", 10.0),
    ]
    params = GAParams(p_crossover=1.0, p_uniform=p_uniform, p_mutation=p_mut)
    for serial in range(20):
        for child in breed(rules, params, rng, serial):
            assert not child.action.startswith("00"), child
            assert child.action[:2] in {"01", "10", "11"}


def test_random_rules_and_covering_act_only_in_the_control_segment() -> None:
    from mrcps.learning.adaptive import random_rules

    rng = np.random.default_rng(5)
    actions = ["10000", "10001", "10011"]
    assert all(r.action in actions for r in random_rules(200, 3, actions, rng))
    assert all(cover("00110", actions, 1.0, GAParams(), rng, n).action in actions for n in range(50))


def test_expert_productions_survive_learning() -> None:
    text = CLYDE.read_text() + "expert_flee: 00010 / 10010 strength=50 source=expert protected\n"
    prog = parse_program(text)
    assert prog.productions[-1].source == "expert" and prog.productions[-1].protected
    sc = load_scenario("clyde").with_program(prog)
    run = AdaptiveSimulation(sc, seed=1, ga=GAParams(period=5, max_rules=9), capacity=3)
    for _ in run.run(600):
        pass
    labels = [r.label for r in run.rules[0]]
    assert "expert_flee" in labels and len(labels) == 9


def test_payoff_is_the_weighted_metrics_and_judges_add_to_it() -> None:
    sc = load_scenario("clyde")
    sim = Simulation(sc, seed=5)
    sim.judges.append(lambda s, rec: {1: 1.0})  # a person who likes every step
    for _ in sim.run(300):
        pass
    m = sim.metrics_json()
    weighted = sum(w * m[k] for k, w in sc.payoff.weights.items() if k in METRICS)
    assert m["payoff"] == pytest.approx(weighted + 301)  # judged at the end of steps 0..300


def test_sim_program_keeps_lock_productions_and_takes_the_header(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    prog = tmp_path / "p.prs"
    prog.write_text("capacity 5\npolicy bid\nalign: 0011* / 10100 strength=3\nchase: 10100 / 10011 strength=2\n")
    sc = load_scenario("fleet").with_program(load_program(prog))
    assert sc.system.options["capacity"] == 5 and sc.system.options["policy"] == "bid"
    labels = [r.label for r in sc.system.robots[0].program.productions]
    assert labels[:2] == ["align", "chase"] and "resume" in labels
    code = main(["sim", "fleet", "--program", str(prog), "--steps", "30", "--json"])
    out = capsys.readouterr().out
    assert code == 0 and "payoff" in json.loads(out.splitlines()[-1])["metrics"]


def test_learn_writes_a_program_the_sim_can_judge(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    out_file = tmp_path / "learned.prs"
    code = main(
        [
            "learn",
            "clyde",
            "--episodes",
            "2",
            "--episode-steps",
            "120",
            "--random",
            "6",
            "--seed",
            "4",
            "--restarts",
            "2",
            "--out",
            str(out_file),
            "--json",
        ]
    )
    result = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert code == 0 and len(result["curve"]) == 4 and len(result["validation"]) == 4
    text = out_file.read_text()
    assert "policy bid" in text and "capacity 4" in text
    parse_rules(text)
    assert main(["sim", "clyde", "--program", str(out_file), "--steps", "50", "--json"]) == 0
    capsys.readouterr()


def test_explain_ranks_by_payoff(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["explain", "clyde", "--steps", "800", "--json"]) == 0
    rows = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert [r["payoff"] for r in rows] == sorted((r["payoff"] for r in rows), reverse=True)
    assert rows[0]["label"] in {"align_on_rats", "chase_rats", "ignore_humans_and_ducks"}


def test_rules_round_trip_through_programs() -> None:
    rules = rules_of(load_program(CLYDE))
    assert [r.label for r in rules][:2] == ["ignore_humans_and_ducks", "halt_far_elephant"]


def test_cli_expert_advice_changes_the_task_and_judges_steps(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["sim", "clyde", "--steps", "200", "--seed", "2", "--json"]) == 0
    plain = json.loads(capsys.readouterr().out.splitlines()[-1])["metrics"]
    args = [
        "sim",
        "clyde",
        "--steps",
        "200",
        "--seed",
        "2",
        "--json",
        "--payoff",
        "rats_caught=100",
        "--judge",
        "learning.judges:every_step",
    ]
    assert main(args) == 0
    advised = json.loads(capsys.readouterr().out.splitlines()[-1])["metrics"]
    extra = 90 * plain["rats_caught"] + 201
    assert advised["payoff"] == pytest.approx(plain["payoff"] + extra)
    assert main(["sim", "clyde", "--payoff", "rats=1"]) == 2
    assert main(["sim", "clyde", "--judge", "no.such:thing"]) == 2
    capsys.readouterr()

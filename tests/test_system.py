"""The engine's step and run loop follow the paper (section II) exactly."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import CLYDE, bits, reference_step, systems
from hypothesis import given
from hypothesis import strategies as st

from mrcps import ConfigError, Feed, MessageError, ProductionSystem, WidthError, load_rules, parse_rules
from mrcps.message_list import ints_to_rows

MATCHERS = ["reference", "hash", "numpy", "numba"]


@given(systems(max_width=130), st.data())
def test_step_agrees_with_plain_reference_for_every_matcher(case, data) -> None:  # type: ignore[no-untyped-def]
    ps, messages = case
    external = data.draw(st.lists(bits(ps.width), max_size=3))
    capacity = data.draw(st.one_of(st.none(), st.integers(1, 6)))
    expected = reference_step(ps, sorted(set(messages)), external, capacity)
    for matcher in MATCHERS:
        system = ProductionSystem(ps, capacity=None, matcher=matcher)
        system.reset(messages)
        system.capacity = capacity
        record = system.step(external)
        assert (record.messages, record.fired, record.dropped) == expected, matcher
        assert record.external == sorted(set(external))


def test_clyde_paper_trace() -> None:
    run = ProductionSystem(load_rules(CLYDE)).run(["00011"])
    lists = [r.messages for r in run]
    assert lists == [["00011"], ["10000"], ["10001"], []]
    assert run.end is not None and (run.end.end, run.end.step) == ("halt", 3)


def test_list_holds_distinct_actions_only() -> None:
    ps = parse_rules("a: 1* / 01\nb: *0 / 01\nc: 10 / 10\n")
    system = ProductionSystem(ps)
    system.reset(["10"])
    record = system.step()
    assert record.messages == ["01", "10"]
    assert record.fired == ["a", "b", "c"]


def test_halt_even_when_negated_only_productions_would_fire() -> None:
    ps = parse_rules("restart: ~1 / 1\n1 / 0\n")
    run = ProductionSystem(ps).run(["1"])
    assert [r.messages for r in run] == [["1"], ["0"], ["1"]]
    assert run.end is not None and (run.end.end, run.end.period) == ("cycle", 2)
    # started empty it halts at once, although `restart` would fire on the empty list
    run = ProductionSystem(ps).run([])
    assert [r.messages for r in run] == [[]]
    assert run.end is not None and run.end.end == "halt" and run.end.step == 0


def test_empty_list_is_only_quiet_while_feed_has_more() -> None:
    ps = parse_rules("~1 / 1\n")
    feed = Feed({3: ["0"]})
    run = ProductionSystem(ps).run([], feed)
    # nothing fires on an empty list (paper: the system stops processing), not even `~1 / 1`: steps
    # 0-2 are quiet; the feed's posting at step 3 starts the system again; once it is over, step 5 halts
    assert [r.messages for r in run] == [[], [], [], ["0"], ["1"], []]
    assert [r.fired for r in run_records(ps, feed)] == [[], [], [], [], ["p1"], []]
    assert run.end is not None and (run.end.end, run.end.step) == ("halt", 5)


def run_records(ps, feed):  # type: ignore[no-untyped-def]
    return list(ProductionSystem(ps).run([], feed))


def test_fixed_point_and_cycle_detection() -> None:
    ps = parse_rules("keep: 1 / 1\n")
    run = ProductionSystem(ps).run(["1"])
    assert run.finish().to_json() == {"end": "fixed_point", "step": 1, "period": 1, "cycle_start": 0}
    ps = parse_rules("00 / 01\n01 / 10\n10 / 00\n")
    end = ProductionSystem(ps).run(["00"]).finish()
    assert (end.end, end.step, end.period, end.cycle_start) == ("cycle", 3, 3, 0)


def test_cycle_is_only_claimed_after_external_input_ends() -> None:
    ps = parse_rules("keep: 1* / 10\n01 / 01\n")
    feed = Feed({0: ["01"], 4: ["11"]})
    run = ProductionSystem(ps).run([], feed)
    end = run.finish()
    # list is {01} on steps 0..3 (renewed) but the feed posts at step 4: no cycle before step 5
    assert end.end == "fixed_point"
    assert end.cycle_start is not None and end.cycle_start >= 4


def test_cycle_not_claimed_over_random_selection() -> None:
    ps = parse_rules("a: ** / 01\nb: ** / 10\nc: ** / 11\n")
    run = ProductionSystem(ps, capacity=1, policy="random", seed=3).run(["00"], max_steps=40)
    end = run.finish()
    assert end.end == "max_steps" and end.step == 40


def test_max_steps() -> None:
    ps = parse_rules("00 / 01\n01 / 00\n")
    run = ProductionSystem(ps).run(["00"], Feed({0: ["00"]}, repeat=True), max_steps=7)
    assert len(list(run)) == 8
    assert run.end is not None and run.end.to_json()["end"] == "max_steps"


def test_priority_policy_keeps_highest_priority_then_strength_then_order() -> None:
    ps = parse_rules(
        "low: 1* / 00 priority=-1\nweak: 1* / 01 strength=0.5\nstrong: 1* / 10 strength=2\nfirst: 1* / 11\n"
    )
    system = ProductionSystem(ps, capacity=2)
    system.reset(["10"])
    record = system.step()
    assert record.messages == ["10", "11"]
    assert record.dropped == ["00", "01"]


def test_external_messages_kept_first_unless_configured() -> None:
    ps = parse_rules("top: 1 / 0 priority=9\n")
    system = ProductionSystem(ps, capacity=1)
    system.reset(["1"])
    assert system.step(["1"]).messages == ["1"]
    system = ProductionSystem(ps, capacity=1, external_first=False)
    system.reset(["1"])
    record = system.step(["1"])
    assert record.messages == ["0"] and record.dropped == ["1"]


@pytest.mark.parametrize("policy", ["strength", "random"])
def test_random_policies_are_seeded_and_record_drops(policy: str) -> None:
    ps = parse_rules("\n".join(f"a{i}: * / {i:04b} strength={i}" for i in range(16)).replace("* /", "**** /"))
    traces = []
    for _ in range(2):
        system = ProductionSystem(ps, capacity=4, policy=policy, seed=11)
        system.reset(["0000"])
        rec = system.step()
        traces.append((rec.messages, rec.dropped))
        assert len(rec.messages) == 4 and len(rec.dropped) == 12 and rec.drew_random
        assert sorted(rec.messages + rec.dropped) == [f"{i:04b}" for i in range(16)]
    assert traces[0] == traces[1]


def test_strength_policy_favours_strong_productions() -> None:
    ps = parse_rules("strong: * / 1 strength=50\nweak: * / 0 strength=1\n")
    kept = []
    system = ProductionSystem(ps, capacity=1, policy="strength", seed=5)
    for _ in range(300):
        system.reset(["1"])
        kept.append(system.step().messages[0])
    assert kept.count("1") > 250


def test_zero_strength_comes_last_under_strength_policy() -> None:
    ps = parse_rules("dead: * / 1 strength=0\nalive: * / 0 strength=0.001\n")
    system = ProductionSystem(ps, capacity=1, policy="strength", seed=0)
    for _ in range(50):
        system.reset(["1"])
        assert system.step().messages == ["0"]


def test_bad_external_message_leaves_list_unchanged() -> None:
    system = ProductionSystem(parse_rules("1* / 01\n"))
    system.reset(["10"])
    with pytest.raises(WidthError, match="3 bits, expected 2"):
        system.step(["101"])
    with pytest.raises(MessageError):
        system.step(["1x"])
    assert list(system.messages) == ["10"]
    assert system.step_index == 0


def test_encoded_rows_are_accepted_and_checked() -> None:
    ps = parse_rules("\n".join(f"p{i}: {i:09b} / {(i + 1) % 512:09b}" for i in range(300)))
    system = ProductionSystem(ps)
    assert system.matcher_name in ("numba", "numpy")
    system.reset(ints_to_rows([5], 9))
    assert system.step().messages == ["000000110"]
    with pytest.raises(WidthError, match="above width"):
        system.step(np.array([[512]], dtype=np.uint64))


@pytest.mark.parametrize("matcher", ["hash", "numpy", "numba"])
def test_encoded_rows_are_checked_by_every_backend(matcher: str) -> None:
    system = ProductionSystem(parse_rules("01 / 10\n"), matcher=matcher)
    system.reset(np.array([[1]], dtype=np.uint64))
    assert system.step(np.array([[3], [3]], dtype=np.uint64)).messages == ["10", "11"]
    with pytest.raises(WidthError, match="above width"):
        system.step(np.array([[4]], dtype=np.uint64))
    with pytest.raises(WidthError, match="shape"):
        system.step(np.array([[1, 2]], dtype=np.uint64))
    with pytest.raises(WidthError, match="uint64"):
        system.step(np.array([[1]], dtype=np.int64))
    assert system.messages.bits() == ["10", "11"]  # a refused posting leaves the list as it was


def test_bad_configuration_is_refused() -> None:
    ps = parse_rules("1 / 0\n")
    with pytest.raises(ConfigError, match="policy"):
        ProductionSystem(ps, policy="loudest")
    with pytest.raises(ConfigError, match="capacity"):
        ProductionSystem(ps, capacity=0)
    with pytest.raises(ConfigError, match="matcher"):
        ProductionSystem(ps, matcher="gpu")


def test_header_capacity_and_policy_are_defaults() -> None:
    ps = parse_rules("capacity 1\npolicy random\n* / 1\n* / 0\n")
    system = ProductionSystem(ps, seed=1)
    assert (system.capacity, system.policy) == (1, "random")
    assert ProductionSystem(ps, capacity=5, policy="priority").capacity == 5


def test_wide_messages_run_at_300_bits() -> None:
    w = 300
    ps = parse_rules(f"a: 1{'*' * (w - 1)} / {'0' * (w - 1)}1\nb: {'*' * (w - 1)}1 / {'1' * w}\n")
    for matcher in MATCHERS:
        run = ProductionSystem(ps, matcher=matcher).run(["1" + "0" * (w - 1)])
        lists = [r.messages for r in run]
        low, high = "0" * (w - 1) + "1", "1" * w
        assert lists == [["1" + "0" * (w - 1)], [low], [high], [low, high], [low, high]], matcher
        assert run.end is not None and (run.end.end, run.end.cycle_start) == ("fixed_point", 3)


def test_trace_is_lazy_and_serialisable() -> None:
    system = ProductionSystem(load_rules(CLYDE))
    rec = system.reset(["00011"])
    assert "messages" not in rec.__dict__
    assert rec.count == 1 and not rec.empty
    assert rec.to_json() == {"step": 0, "messages": ["00011"], "fired": [], "dropped": [], "external": ["00011"]}


@pytest.mark.parametrize("matcher", ["hash", "numpy", "numba"])
def test_int_postings_are_checked_on_every_backend(matcher: str) -> None:
    system = ProductionSystem(parse_rules("a: 1** / 011\n"), matcher=matcher)
    system.reset([4, 5])
    assert system.step([1, 2]).messages == ["001", "010", "011"]
    for bad in ([8], [1, -1]):
        with pytest.raises(WidthError):
            system.step(bad)
    assert list(system.messages) == ["001", "010", "011"]  # a refused posting leaves the list as it was


@given(systems(max_width=130), systems(max_width=130), st.sampled_from(MATCHERS))
def test_satisfied_by_matches_any_list_and_leaves_the_run_as_it_was(
    case: tuple[object, list[str]], other: tuple[object, list[str]], matcher: str
) -> None:
    """``satisfied_by`` answers "what would this list fire" without touching the list or the matcher:
    the run that asks it at every step is the run that never does."""
    ps, messages = case
    probe = [m for m in other[1] if len(m) == ps.width] or messages  # type: ignore[attr-defined]
    asked, plain = ProductionSystem(ps, matcher=matcher), ProductionSystem(ps, matcher=matcher)  # type: ignore[arg-type]
    asked.reset(messages)
    plain.reset(messages)
    for _ in range(3):
        fresh = ProductionSystem(ps, matcher="reference")  # type: ignore[arg-type]
        fresh.reset(probe)
        assert asked.satisfied_by(probe) == fresh.satisfied_now()
        assert asked.satisfied_now() == plain.satisfied_now()
        a, b = asked.step(), plain.step()
        assert (a.messages, a.fired) == (b.messages, b.fired)


def test_a_run_keeps_the_collector_off_what_was_alive_and_gives_it_back() -> None:
    import gc

    gc.unfreeze()  # whatever an earlier test left frozen
    ps = ProductionSystem(parse_rules("0* / 11\n1* / 01\n"))
    abandoned = iter(ps.run(["00"], max_steps=50))
    next(abandoned)  # left before its end: what it froze is given back when the next run starts
    run = ps.run(["00"], max_steps=5)
    first = next(iter(run))
    assert first.step == 0 and gc.get_freeze_count() > 0  # frozen while the run goes on
    list(run)
    assert gc.get_freeze_count() == 0  # everything handed back to the collector at the end
    gc.freeze()  # someone else froze the heap: a run neither refreezes it nor gives it back
    try:
        mine = gc.get_freeze_count()
        list(ps.run(["00"], max_steps=3))
        assert 0 < gc.get_freeze_count() <= mine  # still frozen, nothing more (freed ones leave it)
    finally:
        gc.unfreeze()

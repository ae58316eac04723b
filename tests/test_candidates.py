"""The one candidate function: vectorised, agreeing with a plain loop, and mergeable robot by robot."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from mrcps import Condition, Production, ProductionSet
from mrcps.bidding import BidParams, effective_bid, specificity
from mrcps.selection import POLICIES, Candidate, Producers, best_per_message, candidates


@st.composite
def sets(draw: st.DrawFn) -> tuple[ProductionSet, list[int], list[int]]:
    width = draw(st.integers(2, 5))
    actions = draw(st.lists(st.integers(0, (1 << width) - 1), min_size=1, max_size=3))
    prods = []
    for i in range(draw(st.integers(1, 12))):
        cond = "".join(draw(st.sampled_from("01*")) for _ in range(width))
        action = format(draw(st.sampled_from(actions)), f"0{width}b")
        prods.append(
            Production(
                (Condition(cond),),
                action,
                f"p{i}",
                draw(st.integers(0, 2)),
                draw(st.sampled_from([0.0, 0.5, 1.0, 2.0])),
            )
        )
    ps = ProductionSet(tuple(prods), width)
    groups = sorted(draw(st.lists(st.integers(0, 2), min_size=len(prods), max_size=len(prods))))
    sat = sorted(draw(st.sets(st.integers(0, len(prods) - 1))))
    return ps, groups, sat


def loop_candidates(
    ps: ProductionSet, groups: list[int], sat: list[int], policy: str, by_group: bool
) -> list[Candidate]:
    local = [sum(1 for g in groups[:i] if g == groups[i]) for i in range(len(groups))]
    best: dict[tuple[int, int], tuple[tuple[float, ...], Candidate]] = {}
    for i in sat:
        p = ps.productions[i]
        order = groups[i] << 32 | local[i]
        value = effective_bid(p.strength, specificity(p), BidParams()) if policy == "bid" else p.strength
        key = (-value, order) if policy == "bid" else (-p.priority, -p.strength, order)
        where = (groups[i] if by_group else 0, p.action_value)
        if where not in best or key < best[where][0]:
            best[where] = (key, Candidate(p.action_value, p.priority, value, order, groups[i]))
    return sorted((c for _, c in best.values()), key=lambda c: c.order)


@given(sets(), st.sampled_from(POLICIES), st.booleans())
def test_candidates_agree_with_a_plain_loop(
    case: tuple[ProductionSet, list[int], list[int]], policy: str, by_group: bool
) -> None:
    ps, groups, sat = case
    local = [sum(1 for g in groups[:i] if g == groups[i]) for i in range(len(groups))]
    got = candidates(Producers.of(ps, groups, local), sat, policy, by_group=by_group)
    assert got == loop_candidates(ps, groups, sat, policy, by_group)


@given(sets(), st.sampled_from(POLICIES))
def test_merging_per_group_candidates_gives_the_whole_sets(
    case: tuple[ProductionSet, list[int], list[int]], policy: str
) -> None:
    ps, groups, sat = case
    local = [sum(1 for g in groups[:i] if g == groups[i]) for i in range(len(groups))]
    producers = Producers.of(ps, groups, local)
    per_group = candidates(producers, sat, policy, by_group=True)
    assert best_per_message(per_group, policy) == candidates(producers, sat, policy)


def test_best_producer_ranks_priority_then_strength_then_file_order() -> None:
    ps = ProductionSet.of(
        [
            Production.of(["1*"], "11", label="a", priority=1, strength=5.0),
            Production.of(["*1"], "11", label="b", priority=2, strength=1.0),
            Production.of(["**"], "11", label="c", priority=2, strength=1.0),
            Production.of(["**"], "01", label="d", strength=0.5),
        ]
    )
    got = candidates(Producers.of(ps), [0, 1, 2, 3], "priority")
    assert [(c.message, c.priority, c.strength, c.order) for c in got] == [(3, 2, 1.0, 1), (1, 0, 0.5, 3)]
    # under bid the highest effective bid wins, whatever the priority
    got = candidates(Producers.of(ps), [0, 1, 2], "bid")
    assert [c.order for c in got] == [0]

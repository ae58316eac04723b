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


def old_select_fair(external, groups, capacity, policy, rng, *, external_first=True, start=0):  # type: ignore[no-untyped-def]
    """The round-robin as first written: every group ranked on its own, one turn per group in a loop."""
    from mrcps.selection import _choose_external, _ranking

    total = len(external) + len({c.message for g in groups for c in g})
    if capacity is None or total <= capacity:
        return [*external, *dict.fromkeys(c.message for g in groups for c in g)], False
    queues, drew = [], False
    if external_first:
        ext_idx, drew = _choose_external(external, capacity, policy, rng)
        kept = [external[i] for i in ext_idx]
    else:
        kept = []
        queues.append(list(external))
    for g in groups:
        order, drew_g = _ranking(g, policy, rng)
        drew = drew or drew_g
        queues.append([g[i].message for i in order])
    kept_set, n = set(kept), len(queues)
    pos, turn = [0] * n, (start % n) if n else 0
    while len(kept) < capacity and any(pos[i] < len(queues[i]) for i in range(n)):
        q = turn % n
        while pos[q] < len(queues[q]) and queues[q][pos[q]] in kept_set:
            pos[q] += 1
        if pos[q] < len(queues[q]):
            kept.append(queues[q][pos[q]])
            kept_set.add(queues[q][pos[q]])
            pos[q] += 1
        turn += 1
    return kept, drew


@st.composite
def fair_cases(draw: st.DrawFn):  # type: ignore[no-untyped-def]
    messages = st.integers(0, 15)
    groups = []
    for g in range(draw(st.integers(0, 5))):
        mine = draw(st.lists(messages, unique=True, max_size=6))
        groups.append(
            [
                Candidate(m, draw(st.integers(0, 2)), draw(st.sampled_from([0.0, 0.5, 1.0, 2.0])), g << 32 | i, g)
                for i, m in enumerate(mine)
            ]
        )
    taken = {c.message for grp in groups for c in grp}
    external = draw(st.lists(st.integers(16, 24), unique=True, max_size=4))
    return external, groups, draw(st.integers(1, 12)), draw(st.integers(0, 9)), draw(st.booleans()), taken


@given(fair_cases(), st.sampled_from(POLICIES), st.integers(0, 3))
def test_fair_selection_deals_as_the_plain_round_robin(case, policy: str, seed: int) -> None:  # type: ignore[no-untyped-def]
    import numpy as np

    from mrcps.selection import select_fair

    external, groups, capacity, start, external_first, _ = case
    rng_a, rng_b = np.random.default_rng(seed), np.random.default_rng(seed)
    got = select_fair(external, groups, capacity, policy, rng_a, external_first=external_first, start=start)
    kept, drew = old_select_fair(external, groups, capacity, policy, rng_b, external_first=external_first, start=start)
    assert (got.kept, got.drew_random) == (kept, drew)
    assert rng_a.random() == rng_b.random()  # the same random numbers were drawn


@given(st.integers(0, 2**20), st.integers(0, 2**32 - 1))
def test_an_order_holds_its_group_above_its_index_for_ints_and_arrays(group: int, index: int) -> None:
    import numpy as np

    from mrcps.candidates import group_of, index_of, order_of

    order = order_of(group, index)
    assert order == group << 32 | index and (group_of(order), index_of(order)) == (group, index)
    for dtype in (np.int64, np.uint64):
        orders = order_of(np.array([group], dtype=dtype), np.array([index], dtype=dtype))
        assert orders.dtype == dtype and orders.tolist() == [order]
        assert group_of(orders).tolist() == [group] and index_of(orders).tolist() == [index]

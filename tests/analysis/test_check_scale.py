"""The fast dead-production analysis equals the reference on diverse care masks (issue 21, "smaller")."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from mrcps.analysis.check import (
    _blocking_numpy,
    blocking_condition,
    blocking_conditions,
    check_productions,
    possible_messages,
)
from mrcps.bits import mask_value
from mrcps.production import Condition, Production, ProductionSet

# (shared, switch) of _blocking_numpy: the default; every mask projected; leapfrog only, never
# switching; leapfrog that switches to projecting at its first chance
PATHS = [(1 / 32, 0.5), (0.0, 0.5), (1e18, 1e18), (1e18, 0.0)]


@st.composite
def diverse_sets(draw: st.DrawFn) -> tuple[ProductionSet, list[str]]:
    """Sets whose conditions each draw their own care mask, actions sometimes clustered, widths 1-100."""
    width = draw(st.sampled_from([1, 2, 5, 8, 24, 63, 64, 65, 100]))
    star = draw(st.sampled_from([0.0, 0.3, 0.5, 0.8, 1.0]))  # how often a condition bit is *
    bits = st.lists(st.booleans(), min_size=width, max_size=width)

    def pattern() -> str:
        cares = draw(st.lists(st.floats(0, 1), min_size=width, max_size=width))
        return "".join("*" if u < star else "01"[b] for u, b in zip(cares, draw(bits), strict=True))

    base = draw(bits)  # actions near one string (a few bits flipped), or uniform
    clustered = draw(st.booleans())

    def action() -> str:
        own = draw(bits)
        if clustered:
            flips = draw(st.sets(st.integers(0, width - 1), max_size=2))
            own = [b ^ (i in flips) for i, b in enumerate(base)]
        return "".join("01"[b] for b in own)

    prods = []
    for i in range(draw(st.integers(1, 40))):
        conds = tuple(Condition(pattern(), draw(st.booleans())) for _ in range(draw(st.integers(1, 3))))
        prods.append(Production(conds, action(), f"q{i}"))
    externals = [pattern() for _ in range(draw(st.integers(0, 3)))]
    return ProductionSet(tuple(prods), width), externals


@settings(max_examples=300, deadline=None)
@given(diverse_sets())
def test_the_fast_dead_production_analysis_equals_the_reference(case) -> None:  # type: ignore[no-untyped-def]
    ps, externals = case
    possible = possible_messages(ps, externals)
    expected = [blocking_condition(p, possible) for p in ps]
    assert blocking_conditions(ps, externals) == expected
    if ps.width <= 64:  # every route through the numpy path gives the same answer
        ext = [mask_value(e) for e in externals]
        for shared, switch in PATHS:
            assert _blocking_numpy(ps, ext, shared=shared, switch=switch) == expected


def test_a_condition_on_a_bit_no_action_sets_is_dead_whichever_the_path() -> None:
    # every action even, conditions wanting the last bit 1 under diverse masks: the leapfrog's
    # worst case (one jump per action), where projecting the mask wins
    width, n = 16, 300
    prods = [Production((Condition("*" * (width - 1) + "1"),), format(2 * i, f"0{width}b"), f"e{i}") for i in range(n)]
    prods += [Production((Condition("10110011" + "*" * 7 + "1"),), "0" * width, "odd")]
    ps = ProductionSet(tuple(prods), width)
    blocked = [str(c) for c in blocking_conditions(ps, []) if c is not None]
    assert blocked == ["*" * (width - 1) + "1"] * n + [prods[-1].conditions[0].pattern]
    for shared, switch in PATHS:
        assert _blocking_numpy(ps, [], shared=shared, switch=switch) == blocking_conditions(ps, [])
    # an external pattern that can post an odd message makes them all live
    assert check_productions(ps, ["*" * width], cover_timeout=1).never_fire == []


def test_the_leapfrog_sees_the_top_bit_at_width_64() -> None:
    top = "1" + "0" * 63
    ps = ProductionSet(
        (
            Production((Condition("1" + "*" * 63),), top, "a"),  # a's own action, top bit set
            Production((Condition("*" * 63 + "1"),), "0" * 64, "b"),  # nothing odd is posted
            Production((Condition("0" + "*" * 62 + "0"),), top, "c"),  # "0...0" is b's action
        ),
        64,
    )
    assert [None if c is None else c.pattern for c in blocking_conditions(ps, [])] == [None, "*" * 63 + "1", None]

"""The paper's emulation of action pass-through."""

from __future__ import annotations

import itertools

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mrcps import ProductionSystem, RuleSyntaxError, expand_passthrough
from mrcps.analysis.passthrough import expand_rules


def test_papers_example() -> None:
    prods = expand_passthrough("01*11", "11*10", label="p")
    assert [(p.label, str(p)) for p in prods] == [("p.0", "01011 / 11010"), ("p.1", "01111 / 11110")]


def test_fixed_condition_digit_is_copied_and_2k_productions() -> None:
    assert [str(p) for p in expand_passthrough("1**", "***")] == [
        "100 / 100",
        "101 / 101",
        "110 / 110",
        "111 / 111",
    ]
    assert [str(p) for p in expand_passthrough("10*", "0*1")] == ["10* / 001"]


@given(
    st.integers(1, 6).flatmap(
        lambda n: st.tuples(st.text("01*", min_size=n, max_size=n), st.text("01*", min_size=n, max_size=n))
    )
)
def test_expansion_emulates_passthrough_on_single_messages(case) -> None:  # type: ignore[no-untyped-def]
    cond, action = case
    prods = expand_passthrough(cond, action)
    k = sum(1 for c, a in zip(cond, action, strict=True) if c == "*" and a == "*")
    assert len(prods) == 2**k
    for bits in itertools.product("01", repeat=len(cond)):
        msg = "".join(bits)
        matching = all(c in ("*", b) for c, b in zip(cond, msg, strict=True))
        posted = {p.action for p in prods if p.satisfied_by([msg])}
        expected = {"".join(b if a == "*" else a for a, b in zip(action, msg, strict=True))} if matching else set()
        assert posted == expected


def test_expand_rules_and_errors() -> None:
    ps = expand_rules("width 3\nx: 1** / 0*1\ny: 0** / 000\n")
    assert [p.label for p in ps] == ["x.0", "x.1", "y"]
    system = ProductionSystem(ps)
    system.reset(["111"])
    assert system.step().messages == ["011"]
    with pytest.raises(RuleSyntaxError, match="single condition") as info:
        expand_rules("1*, 0* / **\n", path="f.prs")
    assert info.value.line == 1 and info.value.path == "f.prs"
    with pytest.raises(RuleSyntaxError, match="negated"):
        expand_rules("~1* / **\n")

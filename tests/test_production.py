"""Conditions, productions, production sets and messages."""

from __future__ import annotations

import pytest

from mrcps import (
    Condition,
    ConfigError,
    MessageError,
    MessageList,
    Production,
    ProductionSet,
    WidthError,
)
from mrcps.bits import check_message, from_bits, mask_value, pattern_matches, to_bits


def test_bits_round_trip_and_validation() -> None:
    assert to_bits(from_bits("00101"), 5) == "00101"
    assert check_message("101", 3) == 5
    with pytest.raises(WidthError, match="expected 4"):
        check_message("101", 4)
    for bad in ("", "1_0", "102", " 10"):
        with pytest.raises(MessageError):
            from_bits(bad)
    assert mask_value("1*0") == (0b101, 0b100)
    assert pattern_matches("1*", ["10", "11", "01", "1"]) == ["10", "11"]


def test_condition_matching_and_negation() -> None:
    c = Condition.parse("0_0*1")
    assert c.pattern == "00*1" and not c.negated and c.specificity == 0.75
    assert c.matches("0001") and c.matches("0011") and not c.matches("1001")
    n = Condition.parse("~00*1")
    assert n.negated and str(n) == "~00*1"
    assert n.satisfied_by([]) and not n.satisfied_by(["0011"]) and n.satisfied_by(["1111"])


def test_production_validation() -> None:
    with pytest.raises(ConfigError, match="at least one condition"):
        Production((), "01")
    with pytest.raises(MessageError):
        Production.of(["0*"], "0*")
    with pytest.raises(WidthError):
        Production.of(["0*"], "011")
    with pytest.raises(ConfigError, match="strength"):
        Production.of(["0"], "1", strength=-0.5)
    p = Production.of(["1*", "~11"], "00", label="x")
    assert p.satisfied_by(["10"]) and not p.satisfied_by(["10", "11"])


def test_production_set_checks_and_labels() -> None:
    a = Production.of(["1"], "0")
    ps = ProductionSet.of([a, Production.of(["0"], "1", label="named"), a])
    assert [p.label for p in ps] == ["p1", "named", "p3"]
    assert ps.by_label("named").action == "1"
    with pytest.raises(KeyError):
        ps.by_label("nope")
    with pytest.raises(ConfigError, match="duplicate label"):
        ProductionSet((Production.of(["1"], "0", label="a"),) * 2, 1)
    with pytest.raises(WidthError):
        ProductionSet((Production.of(["1"], "0", label="a"),), 2)
    with pytest.raises(WidthError):
        ProductionSet.of([])


def test_message_list_is_distinct_sorted_and_validated() -> None:
    ml = MessageList.of(["10", "01", "10", 3], width=2)
    assert list(ml) == ["01", "10", "11"] and len(ml) == 3
    assert "01" in ml and "00" not in ml and "0x" not in ml
    assert ml == MessageList([1, 2, 3], 2) and hash(ml) == hash(MessageList([3, 2, 1], 2))
    with pytest.raises(WidthError):
        MessageList.of([4], width=2)
    with pytest.raises(MessageError):
        MessageList.of([1.5], width=2)  # type: ignore[list-item]

"""The fast matchers agree with the reference matcher (hypothesis), at widths 1..300."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import CLYDE, systems
from hypothesis import given

from mrcps import ArrayMatcher, HashMatcher, ReferenceMatcher
from mrcps.bits import from_bits
from mrcps.matching import CompiledSet, make_matcher
from mrcps.rulefile import load_rules, parse_rules

try:
    import numba  # noqa: F401

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - the test extra installs numba
    HAVE_NUMBA = False


def _all_agree(ps, messages):  # type: ignore[no-untyped-def]
    values = [from_bits(m) for m in messages]
    expected = ReferenceMatcher(ps).satisfied_ints(values)
    compiled = CompiledSet.build(ps)
    assert HashMatcher(compiled).satisfied_ints(values) == expected
    assert ArrayMatcher(compiled, use_numba=False).satisfied_ints(values) == expected
    if HAVE_NUMBA:
        assert ArrayMatcher(compiled, use_numba=True).satisfied_ints(values) == expected
    return expected


@given(systems())
def test_fast_matchers_agree_with_reference(case) -> None:  # type: ignore[no-untyped-def]
    ps, messages = case
    _all_agree(ps, messages)


@given(systems(max_width=300, max_productions=40))
def test_fast_matchers_agree_on_larger_sets(case) -> None:  # type: ignore[no-untyped-def]
    ps, messages = case
    _all_agree(ps, messages + messages[:2])  # duplicates on the list change nothing


def test_reference_matcher_follows_the_paper() -> None:
    ps = load_rules(CLYDE)
    ref = ReferenceMatcher(ps)
    labels = [p.label for p in ps]
    fired = [labels[i] for i in ref.satisfied_ints([from_bits("00111"), from_bits("00001")])]
    assert fired == ["ignore_humans_and_ducks", "align_on_rats"]


def test_negated_condition_holds_on_empty_list_and_fails_when_matched() -> None:
    ps = parse_rules("~1* / 01\n1*, ~*1 / 11\n")
    for kind in ("reference", "hash", "numpy"):
        m = make_matcher(ps, kind)
        assert m.satisfied_ints([]) == [0]
        assert m.satisfied_ints([0b10]) == [1]
        assert m.satisfied_ints([0b10, 0b01]) == []


@pytest.mark.parametrize("width", [1, 63, 64, 65, 128, 300])
def test_widths_around_word_boundaries(width: int) -> None:
    one = "1" + "*" * (width - 1)
    last = "*" * (width - 1) + "1"
    ps = parse_rules(f"a: {one} / {'0' * width}\nb: {last}, ~{one} / {'1' * width}\n")
    cases = {
        "0" * width: [],
        "1" + "0" * (width - 1): [0],
        "0" * (width - 1) + "1": [1] if width > 1 else [0],
    }
    for msg, expected in cases.items():
        got = _all_agree(ps, [msg])
        assert got == expected


def test_unknown_matcher_is_refused() -> None:
    from mrcps import ConfigError

    with pytest.raises(ConfigError, match="unknown matcher"):
        make_matcher(parse_rules("1 / 0\n"), "quantum")


def test_array_matcher_handles_empty_rows() -> None:
    ps = parse_rules("~1 / 1\n1 / 0\n")
    m = ArrayMatcher(CompiledSet.build(ps), use_numba=False)
    assert m.satisfied_mask(np.zeros((0, 1), dtype=np.uint64)).tolist() == [True, False]

"""The fast matchers agree with the reference matcher (hypothesis), at widths 1..300."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import CLYDE, systems
from hypothesis import given
from hypothesis import strategies as st

from mrcps import ArrayMatcher, HashMatcher, ReferenceMatcher
from mrcps.bits import from_bits
from mrcps.matching import CompiledSet, make_matcher
from mrcps.message_list import ints_to_rows, rows_to_ints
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


def _reference_step(ps, messages: set[int], ext: list[int]) -> tuple[list[int], set[int]]:  # type: ignore[no-untyped-def]
    sat = ReferenceMatcher(ps).satisfied_ints(sorted(messages))
    return sat, set(ext) | {ps.productions[i].action_value for i in sat}


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
@given(systems(max_width=300, max_productions=30), st.data())
def test_built_lists_and_prepared_postings_agree_with_reference(case, data) -> None:  # type: ignore[no-untyped-def]
    """Lists built by ArrayMatcher.union, matched from remembered conditions, with postings that repeat
    (prepared once), hold duplicates, hold actions, or change in place, give the reference's steps."""
    ps, messages = case
    width = ps.width
    memo = data.draw(st.sampled_from([0, 1 << 20]))  # evicting at once, or keeping
    matcher = ArrayMatcher(CompiledSet.build(ps), use_numba=True, memo_bytes=memo)
    actions = [p.action for p in ps] or ["0" * width]
    pool = [
        data.draw(st.lists(st.sampled_from(messages + actions) if messages else st.sampled_from(actions), max_size=6))
        for _ in range(3)
    ]
    arrays = [ints_to_rows([from_bits(m) for m in post], width) for post in pool]
    rows = ints_to_rows(sorted({from_bits(m) for m in messages}), width)
    state = set(rows_to_ints(rows))
    for _ in range(data.draw(st.integers(1, 8))):
        k = data.draw(st.integers(0, len(arrays) - 1))
        if data.draw(st.booleans()) and len(arrays[k]):  # a world that rewrites its buffer in place
            arrays[k][0] = ints_to_rows([from_bits(data.draw(st.sampled_from(actions)))], width)[0]
        sat_mask = matcher.satisfied_mask(rows)
        expected_sat, state = _reference_step(ps, state, rows_to_ints(arrays[k]))
        assert [int(i) for i in np.flatnonzero(sat_mask)] == expected_sat
        rows = matcher.union(arrays[k], sat_mask)
        got = rows_to_ints(rows)
        assert len(got) == len(set(got)) and set(got) == state and not rows.flags.writeable
    # a copy of a built list is matched afresh, with the same result
    assert (matcher.satisfied_mask(rows.copy()) == matcher.satisfied_mask(rows)).all()


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
@given(systems(max_width=130, max_productions=20))
def test_compiled_fast_path_agrees_with_the_plain_kernel(case) -> None:  # type: ignore[no-untyped-def]
    from mrcps import _kernels

    ps, messages = case
    matcher = ArrayMatcher(CompiledSet.build(ps), use_numba=True)
    rows = ints_to_rows([from_bits(m) for m in messages], ps.width)
    plain = _kernels.match(rows, *matcher.tables())
    assert (matcher.satisfied_mask(rows) == plain).all()


def test_array_matcher_pickles_without_its_memory() -> None:
    import pickle

    ps = parse_rules("1* / 01\n01 / 11\n")
    m = ArrayMatcher(CompiledSet.build(ps))
    rows = ints_to_rows([0b10], 2)
    if m.compiled_loop:
        built = m.union(rows, m.satisfied_mask(rows))
        m.satisfied_mask(built)
    copy = pickle.loads(pickle.dumps(m))
    assert copy.compiled_loop == m.compiled_loop
    assert copy.satisfied_mask(rows).tolist() == m.satisfied_mask(rows).tolist() == [True, False]


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
def test_prepared_postings_are_kept_within_their_memory_bound() -> None:
    ps = parse_rules("1*** / 0001\n*1** / 0010\n")
    m = ArrayMatcher(CompiledSet.build(ps), use_numba=True, memo_bytes=200)
    rows = ints_to_rows([0b1000], 4)
    sat = m.satisfied_mask(rows)
    postings = [ints_to_rows([v, v ^ 0b0100], 4) for v in range(16)]
    for _ in range(3):
        for p in postings:
            built = m.union(p.copy(), sat)  # equal content in a new array is recognised
            assert set(rows_to_ints(built)) == set(rows_to_ints(p)) | {0b0001}
            assert m._memo_size <= m.memo_bytes
    assert 0 < len(m._memo) < len(postings)


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
def test_a_system_with_no_memo_bytes_prepares_every_posting_afresh() -> None:
    from mrcps import ProductionSystem

    ps = parse_rules("1*** / 0001\n*1** / 0010\n")
    kept, fresh = ProductionSystem(ps, matcher="numba"), ProductionSystem(ps, matcher="numba", memo_bytes=0)
    posting = ints_to_rows([0b1000, 0b0100], 4)
    for system in (kept, fresh):
        for _ in range(3):
            system.step(posting.copy())
    assert kept.step_index == fresh.step_index == 3
    assert len(kept._backend.matcher._memo) == 1 and not fresh._backend.matcher._memo  # type: ignore[union-attr]


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
def test_union_refuses_rows_of_another_width() -> None:
    from mrcps import WidthError

    m = ArrayMatcher(CompiledSet.build(parse_rules("1 / 0\n")), use_numba=True)
    sat = m.satisfied_mask(np.zeros((0, 1), dtype=np.uint64))
    with pytest.raises(WidthError, match="shape"):
        m.union(np.zeros((1, 2), dtype=np.uint64), sat)

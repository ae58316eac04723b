"""A rate is measured with enough time or reported unmeasurable, never divided by next to nothing."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from mrcps.sim.timing import MIN_SECONDS, measure_rate, ratio, timed


def test_a_rate_of_no_time_is_unmeasurable_not_a_huge_number() -> None:
    seen: list[int] = []

    def instant(work: int) -> float:
        seen.append(work)
        return 0.0

    rate = measure_rate(instant, 100)
    assert rate.per_second is None and rate.rounded() is None and rate.seconds_per_unit is None
    assert seen == [100, 1000, 10000]  # repeated with more work before giving up
    assert rate.reason is not None and "10,000 units" in rate.reason and "20 ms" in rate.reason


def test_a_negative_difference_of_two_timings_is_unmeasurable() -> None:
    assert measure_rate(lambda work: -0.003, 50).per_second is None


def test_a_real_tiny_workload_is_repeated_with_more_work_until_measurable() -> None:
    rate = measure_rate(timed(lambda work: sum(range(work))), 1, tries=12)
    assert rate.per_second is not None and rate.seconds >= MIN_SECONDS and rate.work > 1


def test_growth_stops_at_max_work() -> None:
    seen: list[int] = []
    measure_rate(lambda w: seen.append(w) or 0.0, 30, max_work=100)  # type: ignore[func-returns-value]
    assert seen == [30, 100]


@settings(max_examples=200)
@given(st.integers(1, 10**9), st.floats(-1.0, 10.0, allow_nan=False))
def test_a_rate_is_bounded_by_its_work_over_the_least_time(work: int, seconds: float) -> None:
    rate = measure_rate(lambda w: seconds, work, tries=1)
    if seconds < MIN_SECONDS:
        assert rate.per_second is None
    else:
        assert rate.per_second is not None and rate.per_second <= work / MIN_SECONDS


def test_ratio_of_an_unmeasurable_figure_is_unmeasurable() -> None:
    assert ratio(10.0, None) is None and ratio(None, 2.0) is None and ratio(1.0, 0.0) is None
    assert ratio(3.0, 2.0) == 1.5

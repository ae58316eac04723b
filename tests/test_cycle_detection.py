"""Cycle detection in bounded memory: a window of digests, then Brent's algorithm."""

from __future__ import annotations

import tracemalloc

from hypothesis import given
from hypothesis import strategies as st

from mrcps.rulefile import parse_rules
from mrcps.system import CycleDetector, ProductionSystem

BITS = 40


def counter_program(bits: int = BITS) -> str:
    """A ``bits``-bit binary counter that never repeats a list: message ``i`` means "bit i is 1".

    Bit i is 1 next step iff (it is 1 and some lower bit is 0) or (it is 0 and all lower bits are
    1); message ``bits`` is a tick that keeps itself (and the list) alive. 40 bits: 821 productions.
    """
    w = max(1, bits.bit_length())
    tag = [format(i, f"0{w}b") for i in range(bits + 1)]
    tick = tag[bits]
    lines = [f"tick: {tick} / {tick}"]
    for i in range(bits):
        lines += [f"keep{i}_{j}: {tag[i]}, ~{tag[j]} / {tag[i]}" for j in range(i)]
        lines.append(f"carry{i}: {', '.join([tick, '~' + tag[i], *tag[:i]])} / {tag[i]}")
    return "\n".join(lines) + "\n"


def test_the_40_bit_counter_runs_in_bounded_memory() -> None:
    ps = parse_rules(counter_program())
    assert len(ps) == 821
    system = ProductionSystem(ps)
    run = system.run([format(BITS, "06b")], max_steps=3000, cycle_window=256)
    tracemalloc.start()
    sizes = []
    for record in run:
        if record.step % 500 == 499:
            sizes.append(tracemalloc.get_traced_memory()[0])
        assert len(run.detector) <= 257
    tracemalloc.stop()
    assert run.end is not None and run.end.end == "max_steps" and run.end.step == 3000
    # the counter's value is the step number: the run really counted and never repeated
    assert sorted(int(m, 2) for m in record.messages if int(m, 2) < BITS) == [i for i in range(BITS) if (3000 >> i) & 1]
    assert max(sizes[2:]) - sizes[1] < 256 << 10, sizes  # no growth once the window is full


def _reference(keys: list[int]) -> tuple[int, int] | None:
    """The unbounded detector: the first repeat of any list, (first step, period)."""
    seen: dict[int, int] = {}
    for t, k in enumerate(keys):
        if k in seen:
            return seen[k], t - seen[k]
        seen[k] = t
    return None


def _sequence(prefix: int, period: int, length: int) -> list[int]:
    return [i if i < prefix else prefix + (i - prefix) % period for i in range(length)]


@given(st.integers(0, 300), st.integers(1, 300), st.integers(0, 64))
def test_detector_agrees_with_the_unbounded_one(prefix: int, period: int, window: int) -> None:
    keys = _sequence(prefix, period, prefix + 4 * max(prefix + 1, period) + period + 2)
    first, exact_period = _reference(keys)  # type: ignore[misc]
    d = CycleDetector(window)
    found = None
    for t, k in enumerate(keys):
        found = d.observe(k.to_bytes(4, "big"), t)
        assert len(d) <= window + 1
        if found is not None:
            break
    assert found is not None
    start, p = found
    assert p == exact_period == period
    if prefix + period <= window:  # the first repetition lies inside the window: exactly the reference
        assert (t, start) == (first + period, first)
    else:
        assert start >= prefix and keys[start] == keys[t]
        assert t <= window + 3 * max(prefix - window + 1, period)

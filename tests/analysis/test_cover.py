"""covers(): SAT-based decision of whether conditions cover {0,1}^n."""

from __future__ import annotations

import itertools
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrcps import Condition, ConfigError, WidthError, covers
from mrcps.bench import fleet_shaped_patterns


def brute_force(patterns: list[str], n: int) -> bool:
    return all(
        any(all(p in ("*", b) for p, b in zip(pat, "".join(bits), strict=True)) for pat in patterns)
        for bits in itertools.product("01", repeat=n)
    )


@given(
    st.integers(1, 8).flatmap(
        lambda n: st.tuples(st.just(n), st.lists(st.text("01**", min_size=n, max_size=n), max_size=12))
    )
)
def test_covers_agrees_with_brute_force(case) -> None:  # type: ignore[no-untyped-def]
    n, patterns = case
    result = covers(patterns, n)
    assert result.covered == brute_force(patterns, n)
    if not result.covered:
        w = result.witness
        assert w is not None and len(w) == n
        assert not any(Condition(p).matches(w) for p in patterns)


def test_papers_covers() -> None:
    assert covers(["*****"], 5)  # the universal condition is the smallest cover
    full = ["".join(b) for b in itertools.product("01", repeat=4)]
    assert covers(full, 4)  # the largest: all 2^n strings
    assert not covers(full[:-1], 4) and covers(full[:-1], 4).witness == "1111"
    assert not covers([], 3).covered


def test_bad_patterns_are_refused() -> None:
    with pytest.raises(WidthError):
        covers(["01"], 3)
    with pytest.raises(ConfigError, match="negated"):
        covers([Condition("01", negated=True)], 2)


def test_practical_size_n64_with_10000_conditions() -> None:
    conds = fleet_shaped_patterns(10_000)
    result = covers(conds, 64)
    assert not result.covered and result.witness is not None
    assert not any(Condition(c).matches(result.witness) for c in conds)
    # adding the witness's complement region makes progress: the witness is now covered
    assert covers([*conds, "*" * 64], 64).covered


def test_practical_size_covered_instance() -> None:
    """10,000 tag-prefixed conditions that do cover {0,1}^64: the solver must prove it (UNSAT)."""
    rng = np.random.default_rng(1)
    conds = []
    for prefix in range(1024):  # every 8-bit tag and 2-bit segment
        head = format(prefix, "010b")
        care = sorted(int(c) for c in rng.choice(np.arange(10, 64), size=3, replace=False))
        for low in range(8):  # a complete split on three payload bits
            chars = list(head + "*" * 54)
            for j, c in enumerate(care):
                chars[c] = "01"[(low >> (2 - j)) & 1]
            conds.append("".join(chars))
    conds += fleet_shaped_patterns(10_000 - len(conds), seed=2)
    assert len(conds) == 10_000
    assert covers(conds, 64).covered
    assert not covers(conds[1:], 64).covered  # without one piece of the split, a hole appears


_WITHOUT_PYSAT = """
import sys
sys.modules["pysat"] = None  # as if python-sat were not installed: `import pysat...` raises ImportError
import mrcps
from mrcps import MrcpsError, covers
assert "pysat" not in {name.split(".")[0] for name, mod in sys.modules.items() if mod is not None}
try:
    covers(["0*"], 2)
except MrcpsError as exc:
    print(f"refused: {exc}")
else:
    raise SystemExit("covers() ran without python-sat")
"""


def test_import_mrcps_works_without_python_sat_and_covers_names_the_package() -> None:
    proc = subprocess.run([sys.executable, "-c", _WITHOUT_PYSAT], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("refused: covers() needs a SAT solver: the python-sat package is not installed")


def test_check_without_python_sat_is_one_clear_error(tmp_path) -> None:  # type: ignore[no-untyped-def]
    rules = tmp_path / "two.prs"
    rules.write_text("0* / 10\n1* / 01\n")
    script = (
        "import sys\nsys.modules['pysat'] = None\nfrom mrcps.cli import main\n"
        f"raise SystemExit(main(['check', {str(rules)!r}]))\n"
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=False)
    assert proc.returncode == 2 and proc.stderr.startswith("mrcps: error: covers() needs a SAT solver")
    assert "python-sat" in proc.stderr and "Traceback" not in proc.stderr


# --- single-message covers with negated conditions (issue 21, item 3) -------------------------


@st.composite
def rule_sets(draw: st.DrawFn) -> tuple[int, str]:
    """A small rule file of width <= 10: conjunctions of positive and negated conditions."""
    n = draw(st.integers(1, 10))
    rows = []
    for i in range(draw(st.integers(1, 6))):
        conds = [
            draw(st.sampled_from(["", "", "~"])) + draw(st.text("01***", min_size=n, max_size=n))
            for _ in range(draw(st.integers(1, 3)))
        ]
        rows.append(f"p{i}: {', '.join(conds)} / {draw(st.text('01', min_size=n, max_size=n))}\n")
    return n, "".join(rows)


@settings(max_examples=200, deadline=None)
@given(rule_sets())
def test_single_message_cover_witnesses_fire_nothing_and_covered_agrees_with_brute_force(case) -> None:  # type: ignore[no-untyped-def]
    from mrcps.analysis.cover import single_message_cover
    from mrcps.rulefile import parse_rules
    from mrcps.system import ProductionSystem

    n, text = case
    ps = parse_rules(text)
    result = single_message_cover((p.conditions for p in ps), n)
    every = ["".join(bits) for bits in itertools.product("01", repeat=n)]
    brute = all(any(p.satisfied_by([x]) for p in ps) for x in every)
    assert not result.undecided and result.covered == brute
    if not result.covered:
        assert result.witness is not None
        system = ProductionSystem(ps)  # the witness, run for one step, fires nothing
        system.reset([result.witness])
        assert system.step().fired == []


def test_a_negated_condition_is_in_the_cover_and_the_witness_is_true(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The issue's case: ``a: ~00 / 01``, ``b: 00 / 10`` is covered (a fires on 01, 10, 11; b on 00)."""
    import json

    prs = tmp_path / "neg.prs"
    prs.write_text("width 2\na: ~00 / 01\nb: 00 / 10\n")
    out = subprocess.run(
        [sys.executable, "-m", "mrcps.cli", "check", str(prs), "--json"], capture_output=True, text=True, check=False
    )
    report = json.loads(out.stdout)
    assert report["cover"] == "covered" and report["cover_excluded"] == []
    assert not any(f["code"] == "cover-excluded" for f in report["findings"])
    prs.write_text("width 2\na: ~00, ~11 / 01\nb: 00 / 10\n")  # 11 alone fires nothing
    report = json.loads(
        subprocess.run(
            [sys.executable, "-m", "mrcps.cli", "check", str(prs), "--json"], capture_output=True, text=True
        ).stdout
    )
    assert report["cover"] == "not covered" and report["uncovered_witness"] == "11"
    run = subprocess.run(
        [sys.executable, "-m", "mrcps.cli", "run", str(prs), "--init", "11", "--steps", "1"],
        capture_output=True,
        text=True,
    )
    assert run.stdout.splitlines()[1] == "step     1  list: (empty)"  # mrcps run agrees: nothing fires on 11

"""A payoff stays finite: a weight that could overflow over a run is refused at load (one line
naming payoff.<metric>), a judge's payoff past the limit at its step; trace lines, --json and
compare never hold inf or NaN (issue 21, item 4: a weight of 1e308 put Infinity into 272 of 302
trace lines and compare printed 'inf ± nan')."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from conftest import ROOT
from hypothesis import given
from hypothesis import strategies as st

from mrcps.cli import main
from mrcps.errors import ConfigError
from mrcps.limits import MAX_PAYOFF_WEIGHT
from mrcps.sim.metrics import METRICS, PayoffFunction

FLEET = (ROOT / "examples" / "scenarios" / "fleet.toml").read_text(encoding="utf-8")


def fleet(tmp_path: Path, payoff: dict[str, float]) -> str:
    """The fleet scenario with a ``[payoff]`` table (its programs found where fleet's are)."""
    text = FLEET.replace('"../', f'"{(ROOT / "examples").as_posix()}/')
    table = "".join(f"{k} = {v!r}\n" for k, v in payoff.items())
    path = tmp_path / "payoff.toml"
    path.write_text(f"{text}\n[payoff]\n{table}", encoding="utf-8")
    return str(path)


def strict(line: str) -> object:
    return json.loads(line, parse_constant=lambda c: pytest.fail(f"not strict JSON: {c}"))


@pytest.mark.parametrize(
    "argv",
    [
        ["sim", "{}", "--steps", "50"],
        ["sim", "{}", "--steps", "50", "--json"],
        ["compare", "{}", "--seeds", "2", "--steps", "50"],
        ["learn", "{}", "--episodes", "1", "--episode-steps", "10"],
        ["explain", "{}", "--steps", "10"],
    ],
    ids=["sim", "sim-json", "compare", "learn", "explain"],
)
def test_a_weight_that_could_overflow_is_refused_at_load(
    argv: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = fleet(tmp_path, {"steps_near_elephant": 1e308, "commands_refused": -1e308})
    trace = tmp_path / "run.jsonl"
    args = [a.format(path) for a in argv] + (["--trace", str(trace)] if argv[0] == "sim" else [])
    assert main(args) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.count("\n") == 1
    assert f"{path}: payoff.steps_near_elephant: a weight of magnitude at most 1e+06" in err
    assert not trace.exists() or trace.stat().st_size == 0  # refused before the run


def test_payoff_option_refuses_a_weight_that_could_overflow(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", "fleet", "--steps", "5", "--payoff", "rats_caught=-1e300"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and "--payoff.rats_caught: a weight of magnitude at most" in err


@given(st.sampled_from(METRICS), st.floats(allow_nan=True, allow_infinity=True))
def test_from_table_accepts_exactly_the_finite_weights_within_the_bound(metric: str, weight: float) -> None:
    if math.isfinite(weight) and abs(weight) <= MAX_PAYOFF_WEIGHT:
        assert PayoffFunction.from_table({metric: weight}, "x.toml: payoff").weights[metric] == weight
    else:
        with pytest.raises(ConfigError, match=f"^x.toml: payoff.{metric}: ") as err:
            PayoffFunction.from_table({metric: weight}, "x.toml: payoff")
        assert "\n" not in str(err.value)


def test_a_payoff_function_built_directly_is_bounded_too() -> None:
    with pytest.raises(ConfigError, match=r"payoff\.rats_caught: a weight of magnitude at most 1e"):
        PayoffFunction({"rats_caught": 1e307})


def test_weights_at_the_bound_keep_trace_json_and_compare_finite(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # every weight at the bound, alternately positive and negative: the sums stay finite
    path = fleet(tmp_path, {m: MAX_PAYOFF_WEIGHT * (-1) ** i for i, m in enumerate(METRICS)})
    trace = tmp_path / "run.jsonl"
    assert main(["sim", path, "--steps", "150", "--json", "--trace", str(trace)]) == 0
    out = capsys.readouterr().out.splitlines()
    last = strict(out[-1])
    assert isinstance(last, dict) and math.isfinite(last["metrics"]["payoff"])
    lines = trace.read_text(encoding="utf-8").splitlines()
    assert len(lines) == 152  # the header and steps 0..150
    for line in lines:
        strict(line)
    assert main(["compare", path, "--seeds", "2", "--steps", "60"]) == 0
    table = capsys.readouterr().out
    assert "inf" not in table and "nan" not in table
    assert main(["compare", path, "--seeds", "2", "--steps", "60", "--json"]) == 0
    strict(capsys.readouterr().out.splitlines()[-1])


def test_a_judge_past_the_limit_ends_the_run_at_its_step(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    trace = tmp_path / "run.jsonl"
    argv = ["sim", "fleet", "--steps", "300", "--json", "--trace", str(trace), "--judge", "sim.judges:too_large"]
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.count("\n") == 1 and "judge too_large: step 5, robot 1: a payoff of 1e+300 is past 1e+12" in err
    lines = trace.read_text(encoding="utf-8").splitlines()
    assert len(lines) == 6  # the header and steps 0..4: the run ended at step 5, not after 300
    for line in lines:
        strict(line)

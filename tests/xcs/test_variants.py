"""Issue 15: the compiled multiplexer problems, the published variants, Woods2, multi-step measures, the CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrcps import ConfigError
from mrcps.cli import main
from mrcps.xcs.envs import MultiplexerEnv, Woods2Env, make_env
from mrcps.xcs.params import PRESETS, XCSParams, parse_param
from mrcps.xcs.population import read_population, write_population
from mrcps.xcs.runner import run_xcs
from mrcps.xcs.system import XCS

needs_numba = pytest.mark.skipif(XCS.FAST is None, reason="numba is not installed")


def test_butz_wilson_preset_step_by_step_is_the_run_of_before(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setattr(XCS, "FAST", None)
    run = run_xcs(make_env("mux6"), 600, seed=3, population=200, every=100, params=PRESETS["butz-wilson"])
    # the curve and population of the code before issue 15 (commit b55e97c), same seed
    assert run.performance == [(100, 0.7), (200, 0.84), (300, 0.9), (400, 0.72), (500, 0.88), (600, 0.94)]
    assert (run.xcs.size, run.xcs.numerosity) == (116, 200)


@needs_numba
@given(st.integers(0, 2**20 - 1))
def test_compiled_multiplexer_answer_is_the_environments(sigma: int) -> None:
    from mrcps.xcs import _fast

    env = MultiplexerEnv(20)
    bits = np.array([(sigma >> (19 - j)) & 1 for j in range(20)], dtype=np.int8)
    assert _fast._mux_answer(np.uint64(sigma), 20, 4) == env.correct(bits)


@needs_numba
@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**32), st.sampled_from(["default", "butz-wilson"]), st.integers(1, 300))
def test_compiled_population_stays_well_formed(seed: int, preset: str, problems: int) -> None:
    from dataclasses import replace

    xcs = XCS(11, 2, replace(PRESETS[preset], N=60, theta_sub=2, theta_GA=2), seed=seed)
    out = xcs.run_multiplexer(problems, 3, 1000.0)
    assert out.shape == (problems,) and set(np.unique(out).tolist()) <= {0, 1}
    s = xcs.size
    live = xcs.num[:s] > 0
    assert int(xcs.num[:s].sum()) == xcs.numerosity <= 60
    assert ((xcs.value[:s] & ~xcs.mask[:s]) == 0).all()  # a value bit only where the condition cares
    assert (xcs.action[:s][live] < 2).all() and (xcs.err[:s][live] >= 0).all() and xcs.t == problems
    # the population continues on the step-by-step path
    xcs.insert_in_population(int(xcs.mask[0]), int(xcs.value[0]), int(xcs.action[0]), 1.0, 0.0, 0.1)
    xcs.delete_from_population()
    assert xcs.numerosity <= 60


@needs_numba
def test_one_seed_gives_one_compiled_run_and_the_multiplexers_are_learned() -> None:
    a = run_xcs(make_env("mux11"), 15000, seed=7, population=800, every=500)
    b = run_xcs(make_env("mux11"), 15000, seed=7, population=800, every=500)
    assert a.performance == b.performance
    assert a.measure == "fraction correct" and [v for _, v in a.performance[-4:]] == [1.0] * 4
    bw = run_xcs(make_env("mux6"), 3000, seed=1, population=400, params=PRESETS["butz-wilson"])
    assert bw.performance[-1][1] >= 0.95


def test_tournament_selection_takes_the_fittest_microclassifier_when_all_enter() -> None:
    xcs = XCS(3, 1, XCSParams(N=100, tau=1.0), seed=0)
    for cond, fit, num in (("1##", 0.9, 3), ("11#", 0.5, 1), ("1#1", 0.4, 2)):
        i = xcs.add(int(cond.replace("0", "1").replace("#", "0"), 2), int(cond.replace("#", "0"), 2), 0, 0, 0, fit)
        xcs.num[i] = num
    assert xcs._select_offspring(np.array([0, 1, 2])) == 1  # 0.5 per microclassifier beats 0.3 and 0.2


def test_uniform_crossover_children_take_each_position_from_a_parent() -> None:
    xcs = XCS(16, 1, XCSParams(N=100, chi=1.0, mu=0.0, theta_GA=0, do_GA_subsumption=False), seed=2)
    a = xcs.add(0xFFFF, 0xFFFF, 0, 0, 0, 0.5)  # all 1s
    b = xcs.add(0xFFFF, 0x0000, 0, 0, 0, 0.5)  # all 0s: both match no common σ, the GA does not care
    xcs.t = 10
    xcs.run_ga(np.array([a, b]), 0)
    xcs.compact(force=True)
    kids = [int(xcs.value[i]) for i in range(xcs.size) if xcs.exp[i] == 0 and i > 1]
    assert kids and all(0 < k < 0xFFFF for k in kids)  # mixed positions (two-point would give runs)


def test_params_parse_and_validate() -> None:
    p = parse_param(PRESETS["butz-wilson"], ["epsilon_0=0.01", "N=50", "do_GA_subsumption=false", "theta_mna=none"])
    assert (p.epsilon_0, p.N, p.do_GA_subsumption, p.theta_mna, p.selection) == (0.01, 50, False, None, "roulette")
    for bad, msg in (
        ("nope=1", "unknown XCS parameter"),
        ("mu=x", "expected a number"),
        ("mu=1.5", r"mu must be in \[0, 1\]"),
        ("N=2.5", "expected an integer"),
        ("selection=best", "selection must be one of"),
        ("beta", "NAME=VALUE"),
        ("nu=inf", "finite"),
    ):
        with pytest.raises(ConfigError, match=msg):
            parse_param(XCSParams(), [bad])


def test_woods2_map_and_optimum() -> None:
    env = Woods2Env()
    assert (env.rows, env.cols, len(env.blank)) == (15, 30, 288)
    d = env.shortest_paths()
    assert set(d.values()) == {1, 2} and env.optimum() == pytest.approx((90 * 1 + 198 * 2) / 288)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    env.pos = (0, 3)  # above the F of ".QQF": south F (110), south-west Q (011)
    obs = env._senses[env.pos]
    assert obs[12:15].tolist() == [1, 1, 0] and obs[15:18].tolist() == [0, 1, 1]
    assert env.step(4)[1:3] == (1000.0, True)
    env.pos = (0, 2)
    assert env.step(4)[1:3] == (0.0, False) and env.pos == (0, 2)  # a rock: stay


def test_woods2_is_learned_and_measured_in_steps_only() -> None:
    run = run_xcs(make_env("woods2"), 600, seed=0, population=800, every=100)
    assert run.measure == "steps"
    assert run.series.min() >= 1 and run.series.max() <= 100  # steps, never a reward of 1,000
    assert (run.series == 1).any()  # some problems end in one step and still count as steps
    assert run.performance[-1][1] <= 2.0  # the optimum is 1.69


def _rows(path: Path) -> int:
    return len(path.read_text().splitlines())


@needs_numba
def test_cli_population_out_and_in(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    csv_path, json_path = tmp_path / "pop.csv", tmp_path / "pop.json"
    base = ["xcs", "mux6", "--problems", "3000", "--every", "1000", "--json"]
    assert main([*base, "--population-out", str(csv_path)]) == 0
    learned = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert learned["performance"][-1][1] == 1.0 and learned["params"]["selection"] == "tournament"
    header = csv_path.read_text().splitlines()[0].split(",")
    assert header[:7] == ["condition", "action", "prediction", "error", "fitness", "numerosity", "experience"]
    assert _rows(csv_path) == learned["population"] + 1
    ev = ["xcs", "mux6", "--problems", "200", "--every", "200", "--json", "--evaluate"]
    assert main([*ev, "--population-in", str(csv_path), "--population-out", str(json_path)]) == 0
    evaluated = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert evaluated["performance"] == [[200, 1.0]] and evaluated["population"] == learned["population"]
    doc = json.loads(json_path.read_text())
    assert doc["inputs"] == 6 and len(doc["classifiers"]) == learned["population"]
    assert 2900 <= doc["time"] < 3000  # from CSV: the last time stamp (the GA's, at the explore problem)
    xcs = read_population(json_path, 6, 2)  # continue learning from it
    assert xcs.numerosity == learned["numerosity"] and xcs.t == doc["time"]
    write_population(xcs, tmp_path / "again.json")
    assert json.loads((tmp_path / "again.json").read_text())["classifiers"] == doc["classifiers"]
    bad = tmp_path / "bad.csv"
    bad.write_text("condition,action,prediction,error,fitness,numerosity,experience\n1#0,0,1,0,0.1,1,0\n")
    with pytest.raises(ConfigError, match=r"bad.csv:2: condition must be 6 characters"):
        read_population(bad, 6, 2)


def test_cli_errors_and_warnings(capsys) -> None:  # type: ignore[no-untyped-def]
    for argv, msg in (
        (["xcs", "mux6", "--param", "foo=1"], "unknown XCS parameter"),
        (["xcs", "mux6", "--param", "mu=abc"], "expected a number"),
        (["xcs", "os:system"], "os:system"),
        (["xcs", "os:sep"], "not an environment factory"),
        (["xcs", "mux6", "--evaluate"], "--population-in"),
        (["xcs", "mux6", "--population-out", "x.txt", "--problems", "5"], "ends in .csv or .json"),
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert msg in err and len(err.splitlines()) == 1 and "Traceback" not in err
    with pytest.raises(SystemExit):
        main(["xcs", "mux6", "--seed", "-1"])
    assert "integer >= 0" in capsys.readouterr().err
    assert main(["xcs", "mux6", "--problems", "100", "--param", "epsilon_0=600"]) == 0
    assert "epsilon_0=10" in capsys.readouterr().err


def test_built_in_environments_do_not_need_gymnasium() -> None:
    code = (
        "import sys; sys.modules['gymnasium'] = None\n"
        "from mrcps.cli import main\n"
        "rcs = [main(['xcs', env, '--problems', '50', '--every', '50']) for env in ('mux6', 'woods2', 'clyde')]\n"
        "print(rcs)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.stdout.splitlines()[-1] == "[0, 0, 2]", proc.stderr
    assert "pip install 'mrcps[xcs]'" in proc.stderr and "Traceback" not in proc.stderr

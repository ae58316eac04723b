"""XCS: the steps of Butz & Wilson 2002, the shipped environments, learning, the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mrcps import ConfigError
from mrcps.cli import main
from mrcps.xcs.envs import MultiplexerEnv, make_env
from mrcps.xcs.params import XCSParams
from mrcps.xcs.runner import run_xcs
from mrcps.xcs.system import XCS


def population(xcs: XCS, rows: list[tuple[str, int, float, float, float, int]]) -> None:
    """Fill a population from (condition over 01#, action, p, ε, F, num)."""
    for cond, a, p, e, f, num in rows:
        mask = int(cond.replace("0", "1").replace("#", "0"), 2)
        value = int(cond.replace("#", "0"), 2)
        i = xcs.add(mask, value, a, p, e, f)
        xcs.num[i] = num


def test_match_set_and_prediction_array() -> None:
    xcs = XCS(3, 2, XCSParams(N=100), seed=0)
    population(
        xcs,
        [
            ("1##", 0, 100.0, 0, 0.5, 1),
            ("10#", 0, 300.0, 0, 0.5, 1),
            ("0##", 1, 50.0, 0, 1.0, 1),
            ("1#1", 1, 1000.0, 0, 0.25, 2),
        ],
    )
    m = xcs.generate_match_set(0b101)
    assert sorted(m.tolist()) == [0, 1, 3]
    pa = xcs.generate_prediction_array(m)
    assert pa[0] == pytest.approx((100 * 0.5 + 300 * 0.5) / 1.0) and pa[1] == pytest.approx(1000.0)
    assert xcs.select_action(pa, explore=False) == 1


def test_covering_adds_the_missing_actions() -> None:
    xcs = XCS(4, 3, XCSParams(N=100), seed=1)
    m = xcs.generate_match_set(0b1010)
    assert sorted(set(xcs.action[m].tolist())) == [0, 1, 2]
    for i in m.tolist():
        assert (0b1010 & int(xcs.mask[i])) == int(xcs.value[i])
        assert (xcs.pred[i], xcs.err[i], xcs.fit[i]) == (10.0, 0.0, 0.01)


def test_update_set_uses_moyenne_adaptive_modifiee_then_beta() -> None:
    p = XCSParams(N=100, do_action_set_subsumption=False)
    xcs = XCS(2, 1, p, seed=0)
    population(xcs, [("1#", 0, 10.0, 0.0, 0.01, 1)])
    a = np.array([0])
    xcs.update_set(a, 1000.0)  # exp 1 < 1/β: p = P exactly, then ε from the new p
    assert xcs.pred[0] == pytest.approx(1000.0) and xcs.err[0] == pytest.approx(0.0) and xcs.exp[0] == 1
    for _ in range(4):
        xcs.update_set(a, 0.0)
    # exp 2..5: running averages, the last (exp 5 = 1/β) already with β
    expected_p = 1000.0
    for e in range(2, 6):
        expected_p += (0.0 - expected_p) * (1 / e if e < 5 else 0.2)
    assert xcs.pred[0] == pytest.approx(expected_p)


def test_fitness_is_relative_accuracy() -> None:
    p = XCSParams(N=100)
    xcs = XCS(2, 1, p, seed=0)
    population(xcs, [("1#", 0, 0.0, 5.0, 0.0, 1), ("11", 0, 0.0, 20.0, 0.0, 1)])
    a = np.array([0, 1])
    xcs.update_fitness(a)
    k2 = 0.1 * (20 / 10) ** -5
    assert xcs.fit[0] == pytest.approx(0.2 * 1 / (1 + k2)) and xcs.fit[1] == pytest.approx(0.2 * k2 / (1 + k2))


def test_deletion_keeps_n_microclassifiers() -> None:
    xcs = XCS(6, 2, XCSParams(N=30), seed=3)
    env = MultiplexerEnv(6)
    obs, _ = env.reset(seed=0)
    for _ in range(200):
        a, a_set, _ = xcs.act(xcs.situation(obs), True)
        obs, r, *_ = env.step(a)
        xcs.update_set(a_set, r)
        xcs.t += 1
        xcs.run_ga(a_set, xcs.situation(obs))
        obs, _ = env.reset()
        assert xcs.numerosity <= 30


@given(st.integers(0, 63), st.integers(0, 2**31))
def test_offspring_of_an_action_set_still_match_the_situation(sigma: int, seed: int) -> None:
    xcs = XCS(6, 2, XCSParams(N=200, theta_GA=0, mu=0.3, chi=1.0), seed=seed)
    m = xcs.generate_match_set(sigma)
    a_set = m[xcs.action[m] == 0]
    xcs.t = 10
    xcs.run_ga(a_set, sigma)
    xcs.compact(force=True)
    s = xcs.size
    children = [i for i in range(s) if xcs.exp[i] == 0 and xcs.action[i] == 0]
    assert children  # the GA ran (θ_GA = 0) and made offspring
    for i in range(s):  # every classifier that niche mutation produced from matching parents matches σ
        if xcs.exp[i] == 0 and xcs.action[i] == 0:
            assert sigma & int(xcs.mask[i]) == int(xcs.value[i])


def test_action_set_subsumption_absorbs_more_specific_classifiers() -> None:
    xcs = XCS(3, 1, XCSParams(N=100, theta_sub=1), seed=0)
    population(xcs, [("1##", 0, 1000.0, 0.0, 0.5, 2), ("11#", 0, 1000.0, 50.0, 0.3, 3), ("0##", 0, 0.0, 0.0, 0.2, 1)])
    xcs.exp[:3] = 5
    xcs.do_action_set_subsumption(np.array([0, 1]))
    xcs.compact(force=True)
    assert xcs.size == 2 and int(xcs.num[0]) == 5


def test_one_seed_gives_one_run() -> None:
    a = run_xcs(make_env("mux6"), 400, seed=5)
    b = run_xcs(make_env("mux6"), 400, seed=5)
    assert a.performance == b.performance and a.xcs.size == b.xcs.size


def test_six_multiplexer_is_learned() -> None:
    run = run_xcs(make_env("mux6"), 3000, seed=0, population=400)
    assert run.measure == "fraction correct" and run.performance[-1][1] >= 0.95


def test_multi_step_environment_from_a_factory() -> None:
    env = make_env("xcs.corridor:make")
    run = run_xcs(env, 1000, seed=0, population=200, every=100)
    assert run.measure == "steps"
    assert run.performance[-1][1] < 6  # close to the shortest walk (at most 5 steps)


def test_environments_and_errors() -> None:
    env = MultiplexerEnv(11)
    state = np.array([0, 1, 1] + [0] * 3 + [1] + [0] * 4, dtype=np.int8)  # address 011 = 3 -> data bit 3
    assert env.correct(state) == 1
    for name in ("mux20", "mux37"):
        assert make_env(name).observation_space.n in (20, 37)
    with pytest.raises(ConfigError):
        make_env("mux7")
    with pytest.raises(ConfigError, match="cannot load"):
        make_env("nowhere:env")
    with pytest.raises(ConfigError, match=r"1\.\.64"):
        XCS(65, 2)


def test_cli_json(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["xcs", "mux6", "--problems", "300", "--every", "100", "--json", "--seed", "2"]) == 0
    out = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert set(out) >= {"env", "problems", "seed", "performance", "population"}
    assert out["env"] == "mux6" and out["problems"] == 300 and [p for p, _ in out["performance"]] == [100, 200, 300]
    assert main(["xcs", "mux9"]) == 2
    capsys.readouterr()


def test_the_mrc_world_as_a_gymnasium_environment() -> None:
    env = make_env("clyde")
    obs, _ = env.reset(seed=1)
    assert env.observation_space.contains(obs) and env.action_space.n == 5
    run = run_xcs(env, 2, seed=0, population=100, every=1)
    assert run.measure == "steps" and run.performance[-1][1] == 200  # an episode is 200 steps


def test_compiled_and_numpy_paths_give_the_same_run(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    if XCS.KERNELS is None:
        pytest.skip("numba is not installed")
    monkeypatch.setattr(XCS, "FAST", None)  # the step-by-step path, with and without its compiled helpers
    compiled = run_xcs(make_env("mux6"), 800, seed=4, population=200)
    monkeypatch.setattr(XCS, "KERNELS", None)
    plain = run_xcs(make_env("mux6"), 800, seed=4, population=200)
    assert compiled.performance == plain.performance
    s = compiled.xcs.size
    assert s == plain.xcs.size
    for name in ("mask", "value", "action", "num", "exp"):
        assert (getattr(compiled.xcs, name)[:s] == getattr(plain.xcs, name)[:s]).all(), name
    for name in ("pred", "err", "fit", "asz"):
        assert np.allclose(getattr(compiled.xcs, name)[:s], getattr(plain.xcs, name)[:s], rtol=0, atol=1e-9), name

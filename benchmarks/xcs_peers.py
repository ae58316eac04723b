"""mrcps's XCS against XCSF, scikit-XCS and the PyPI ``xcs`` package on the 6-, 11- and 20-multiplexer.

Needs the ``bench`` extra (``pip install -e '.[bench]'``); a peer that is not installed is left
out. Two parts, each printing one JSON line per row:

* ``speed``: microseconds per explore problem and the exploit problem that follows it, mrcps
  through :func:`mrcps.xcs.runner.run_xcs` (the path ``mrcps xcs`` runs) and each peer through
  its own Python interface, interleaved in one process pinned to one core (``--core``), over
  ``--problems`` problems (3,000 and 20,000 by default), ``--rounds`` rounds; the ratio is
  per round (peer time ÷ mrcps time), then the median and range.
* ``learning``: explore problems until the fraction correct over the last 50 exploit problems
  reaches 1.0 and stays there to the end of the run (recorded every 50 problems), per seed,
  and the median over ``--seeds`` seeds; a seed that never gets there counts as the run's length.

Configured equivalently, as far as each allows: N 400 / 800 / 2,000; reward 1,000 / 0; β 0.2,
α 0.1, ε0 10, ν 5, θ_GA 25, χ 0.8, μ 0.04, θ_del 20, δ 0.1, θ_sub 20, P# 0.33, p_I 10, ε_I 0,
F_I 0.01, fitness of offspring × 0.1, GA subsumption and action-set subsumption on; random
situations, explore problems with a random action, exploit problems with the best one.

* **mrcps** ``default`` (tournament τ 0.4, uniform crossover) and ``butz-wilson`` (roulette,
  two-point crossover).
* **XCSF** 1.5 (``xcsf.XCS``): ternary conditions with ``bits 1`` (an input is 0.0 or 1.0) and
  ``p_dontcare`` 0.33, integer actions, constant predictions, ``loss_func mae``, ``e0`` 10,
  ``ea.select_type roulette``, ``theta_ea`` 25, ``p_crossover`` 0.8, ``fit_reduc`` 0.1,
  ``err_reduc`` 1, ``ea.subsumption`` and ``set_subsumption`` on, ``theta_sub`` 20,
  ``pop_init`` off, ``m_probation`` off (10^9), one thread; each problem is ``init_trial``,
  ``init_step``, ``decision``, ``update(reward, done=True)``, ``end_step``, ``end_trial``. What
  XCSF does its own way: uniform crossover and self-adaptive mutation of the ternary condition
  (its only ones), the EA's clock counts action sets rather than problems, and its exploit
  problems update the predictions (no EA).
* **scikit-XCS** 1.0.8 (``skXCS.XCS``): the parameters above (``p_general`` 0.33,
  ``init_prediction`` 10, ``do_action_set_subsumption`` on, ``theta_select`` 0.5 for its
  tournament); it is a supervised learner: ``fit`` runs iterations that explore with
  probability ``p_explore`` 0.5 and exploit otherwise (exploit iterations also update), over a
  data set of random situations (the whole truth table of the 6- and 11-multiplexer; random rows
  of the 20-multiplexer, fresh for each iteration). Its explore problems are counted as half its
  iterations; its learning curve is its own moving mean over the last 50 exploit iterations.
* **PyPI xcs** 1.0 (``xcs.XCSAlgorithm`` on ``MUXProblem``): ``max_population_size`` N and the
  parameters above by their names there; it learns on every problem (its exploration
  probability is ``exploration_probability``, set to 1.0 for explore problems), so only its
  speed per learning problem is measured (µs per explore problem; no exploit problem).

    python benchmarks/xcs_peers.py speed [--problems 3000 20000] [--rounds 3]
    python benchmarks/xcs_peers.py learning [--seeds 5] [--peers mrcps,xcsf,skxcs]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from mrcps.sim.timing import measure_rate
from mrcps.xcs.envs import MUX, make_env
from mrcps.xcs.params import PRESETS
from mrcps.xcs.runner import run_xcs

SIZES = {6: 400, 11: 800, 20: 2000}
LEARN_PROBLEMS = {6: 5000, 11: 20000, 20: 100000}


def _truth(states: np.ndarray, address_bits: int) -> np.ndarray:
    w = 1 << np.arange(address_bits - 1, -1, -1)
    return states[np.arange(len(states)), address_bits + states[:, :address_bits].astype(np.int64) @ w].astype(int)


# --- mrcps ------------------------------------------------------------------------------------


def mrcps_flags(bits: int, problems: int, seed: int, preset: str = "default") -> tuple[np.ndarray, float]:
    """Exploit-problem correctness per explore problem, and the seconds taken (``run_xcs``)."""
    params = dataclasses.replace(PRESETS[preset], N=SIZES[bits])
    start = time.perf_counter()
    run = run_xcs(make_env(f"mux{bits}"), problems, seed=seed, params=params, every=100)
    return run.series.astype(np.int8), time.perf_counter() - start


def mrcps_seconds(bits: int, problems: int, seed: int, preset: str = "default") -> float:
    params = dataclasses.replace(PRESETS[preset], N=SIZES[bits])
    start = time.perf_counter()
    run_xcs(make_env(f"mux{bits}"), problems, seed=seed, params=params, every=100)
    return time.perf_counter() - start


# --- XCSF -------------------------------------------------------------------------------------


def xcsf_model(bits: int, seed: int) -> Any:
    import xcsf

    return xcsf.XCS(
        x_dim=bits,
        y_dim=1,
        n_actions=2,
        omp_num_threads=1,
        random_state=seed,
        pop_size=SIZES[bits],
        pop_init=False,
        max_trials=1,
        perf_trials=1000,
        loss_func="mae",
        set_subsumption=True,
        theta_sub=20,
        e0=10,
        alpha=0.1,
        nu=5,
        beta=0.2,
        delta=0.1,
        theta_del=20,
        init_fitness=0.01,
        init_error=0,
        m_probation=10**9,
        stateful=True,
        compaction=False,
        ea={
            "select_type": "roulette",
            "theta_ea": 25,
            "lambda": 2,
            "p_crossover": 0.8,
            "err_reduc": 1.0,
            "fit_reduc": 0.1,
            "subsumption": True,
            "pred_reset": False,
        },
        condition={"type": "ternary", "args": {"bits": 1, "p_dontcare": 0.33}},
        action={"type": "integer"},
        prediction={"type": "constant"},
    )


def xcsf_flags(bits: int, problems: int, seed: int) -> tuple[np.ndarray, float]:
    model = xcsf_model(bits, seed)
    rng = np.random.default_rng(seed)
    states = rng.integers(0, 2, size=(2 * problems, bits)).astype(np.float64)
    answers = _truth(states, MUX[bits])
    flags = np.zeros(problems, dtype=np.int8)
    start = time.perf_counter()
    for i in range(problems):
        for j, explore in ((2 * i, True), (2 * i + 1, False)):
            model.init_trial()
            model.init_step()
            a = model.decision(states[j], explore)
            ok = a == answers[j]
            model.update(1000.0 if ok else 0.0, True)
            model.end_step()
            model.end_trial()
            if not explore:
                flags[i] = ok
    return flags, time.perf_counter() - start


# --- scikit-XCS -------------------------------------------------------------------------------


def skxcs_model(bits: int, iterations: int, seed: int) -> Any:
    from skXCS import XCS

    return XCS(
        learning_iterations=iterations,
        N=SIZES[bits],
        p_general=0.33,
        beta=0.2,
        alpha=0.1,
        e_0=10,
        nu=5,
        theta_GA=25,
        p_crossover=0.8,
        p_mutation=0.04,
        theta_del=20,
        delta=0.1,
        init_prediction=10,
        init_e=0,
        init_fitness=0.01,
        p_explore=0.5,
        do_GA_subsumption=True,
        do_action_set_subsumption=True,
        max_payoff=1000,
        theta_sub=20,
        random_state=seed,
    )


def skxcs_data(bits: int, rows: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    if bits <= 11:
        states = ((np.arange(2**bits)[:, None] >> np.arange(bits - 1, -1, -1)) & 1).astype(np.int64)
    else:
        states = np.random.default_rng(seed).integers(0, 2, size=(rows, bits))
    return states, _truth(states, MUX[bits])


def skxcs_curve(bits: int, problems: int, seed: int) -> tuple[np.ndarray, float]:
    """Its moving accuracy over the last 50 exploit iterations after each pair of iterations."""
    model = skxcs_model(bits, 2 * problems, seed)
    x, y = skxcs_data(bits, 2 * problems, seed)
    start = time.perf_counter()
    model.fit(x, y)
    seconds = time.perf_counter() - start
    tracking = model.record.trackingDict
    acc = np.array([tracking[k][0] for k in sorted(tracking)], dtype=float)
    return acc[1::2][:problems], seconds


def skxcs_seconds(bits: int, problems: int, seed: int) -> float:
    return skxcs_curve(bits, problems, seed)[1]


# --- PyPI xcs ---------------------------------------------------------------------------------


def pypi_xcs_seconds(bits: int, problems: int, seed: int) -> float:
    import random

    import xcs
    from xcs.scenarios import MUXProblem

    random.seed(seed)
    scenario = MUXProblem(training_cycles=problems, address_size=MUX[bits])
    algorithm = xcs.XCSAlgorithm()
    algorithm.max_population_size = SIZES[bits]
    algorithm.learning_rate = 0.2
    algorithm.accuracy_coefficient = 0.1
    algorithm.error_threshold = 10
    algorithm.accuracy_power = 5
    algorithm.ga_threshold = 25
    algorithm.crossover_probability = 0.8
    algorithm.mutation_probability = 0.04
    algorithm.deletion_threshold = 20
    algorithm.fitness_threshold = 0.1
    algorithm.subsumption_threshold = 20
    algorithm.wildcard_probability = 0.33
    algorithm.initial_prediction = 10
    algorithm.initial_error = 0
    algorithm.initial_fitness = 0.01
    algorithm.exploration_probability = 1.0
    algorithm.do_ga_subsumption = True
    algorithm.do_action_set_subsumption = True
    model = algorithm.new_model(scenario)
    start = time.perf_counter()
    model.run(scenario, learn=True)
    return time.perf_counter() - start


def per_problem(seconds_of: Callable[[int], float], problems: int) -> float | None:
    """Seconds per problem of ``seconds_of(problems)``: more problems while too quick to measure,
    ``None`` if still so (:func:`mrcps.sim.timing.measure_rate`)."""
    return measure_rate(seconds_of, problems).seconds_per_unit


# --- the two parts --------------------------------------------------------------------------


def _available(name: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(name) is not None


def first_stays_full(curve: np.ndarray, every: int = 50) -> int:
    """The first recorded problem (every ``every``) after which the moving mean stays at 1.0."""
    points = curve[every - 1 :: every]
    bad = np.flatnonzero(points < 1.0 - 1e-9)
    if len(bad) == len(points):
        return len(curve)
    return int((bad[-1] + 2 if len(bad) else 1) * every)


def _moving(flags: np.ndarray) -> np.ndarray:
    cum = np.concatenate([[0.0], np.cumsum(flags, dtype=float)])
    idx = np.arange(1, len(flags) + 1)
    lo = np.maximum(0, idx - 50)
    return (cum[idx] - cum[lo]) / (idx - lo)


def speed(args: argparse.Namespace) -> None:
    peers: dict[str, Callable[[int, int, int], float]] = {}
    if _available("xcsf"):
        peers["xcsf"] = lambda b, p, s: xcsf_flags(b, p, s)[1]
    if _available("skXCS") and not args.fast_only:
        peers["skxcs"] = skxcs_seconds
    if _available("xcs") and not args.fast_only:
        peers["pypi_xcs"] = pypi_xcs_seconds
    for bits in (6, 11, 20):
        mrcps_seconds(bits, 50, 0)  # load the compiled kernels
    for problems in args.problems:
        for bits in (6, 11, 20):
            # seconds per problem, each measured with more problems while too quick (None if still so)
            rows: dict[str, list[float | None]] = {"mrcps": [], **{k: [] for k in peers}}
            for r in range(args.rounds):
                rows["mrcps"].append(per_problem(lambda n, b=bits, r=r: mrcps_seconds(b, n, r), problems))
                for name, fn in peers.items():
                    slow = name in ("skxcs", "pypi_xcs")
                    n = min(problems, args.slow_problems) if slow else problems
                    rows[name].append(per_problem(lambda k, b=bits, r=r, fn=fn: fn(b, k, r), n))
            out: dict[str, Any] = {"bits": bits, "N": SIZES[bits], "problems": problems, "rounds": args.rounds}
            for name, secs in rows.items():
                measured = [x for x in secs if x is not None]
                out[f"{name}_us"] = round(float(np.median(measured)) * 1e6, 2) if measured else None
            for name in peers:
                ratios = [
                    b / a for a, b in zip(rows["mrcps"], rows[name], strict=True) if a is not None and b is not None
                ]
                out[f"{name}_over_mrcps"] = (
                    [round(float(np.median(ratios)), 1), round(min(ratios), 1), round(max(ratios), 1)]
                    if ratios
                    else None
                )
            print(json.dumps(out), flush=True)


def learning(args: argparse.Namespace) -> None:
    wanted = args.peers.split(",")
    for bits in args.bits:
        problems = LEARN_PROBLEMS[bits]
        runs: dict[str, Callable[[int], np.ndarray]] = {}
        if "mrcps" in wanted:
            runs["mrcps"] = lambda s, b=bits, p=problems: _moving(mrcps_flags(b, p, s)[0])
            runs["mrcps_butz_wilson"] = lambda s, b=bits, p=problems: _moving(mrcps_flags(b, p, s, "butz-wilson")[0])
        if "xcsf" in wanted and _available("xcsf"):
            runs["xcsf"] = lambda s, b=bits, p=problems: _moving(xcsf_flags(b, p, s)[0])
        if "skxcs" in wanted and _available("skXCS") and bits <= args.skxcs_max_bits:
            runs["skxcs"] = lambda s, b=bits, p=problems: skxcs_curve(b, p, s)[0]
        for name, fn in runs.items():
            firsts = [first_stays_full(fn(s)) for s in range(args.seeds)]
            print(
                json.dumps(
                    {
                        "bits": bits,
                        "N": SIZES[bits],
                        "peer": name,
                        "problems": problems,
                        "seeds": args.seeds,
                        "first_stays_100pct": firsts,
                        "median": float(np.median(firsts)),
                    }
                ),
                flush=True,
            )


def main() -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    sub = parser.add_subparsers(dest="part", required=True)
    s = sub.add_parser("speed")
    s.add_argument("--problems", type=int, nargs="+", default=[3000, 20000])
    s.add_argument("--rounds", type=int, default=3)
    s.add_argument("--slow-problems", type=int, default=2000, help="problems for the pure-Python peers (scaled)")
    s.add_argument("--fast-only", action="store_true", help="mrcps and XCSF only")
    s.add_argument("--core", type=int, default=1)
    ln = sub.add_parser("learning")
    ln.add_argument("--seeds", type=int, default=5)
    ln.add_argument("--bits", type=int, nargs="+", default=[6, 11, 20])
    ln.add_argument("--peers", default="mrcps,xcsf,skxcs")
    ln.add_argument("--skxcs-max-bits", type=int, default=11, help="scikit-XCS is slow: larger ones are skipped")
    ln.add_argument("--core", type=int, default=1)
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {args.core})
    speed(args) if args.part == "speed" else learning(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

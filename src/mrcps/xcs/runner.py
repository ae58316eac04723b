"""Running XCS on an environment: explore and exploit problems alternating (Wilson 1995).

An explore problem learns (random actions in single-step problems; in multi-step ones a random
action with probability ``p_explr``, the best otherwise); an exploit problem takes the best
action and does not learn. Performance is recorded over a moving window of 50 exploit problems:
fraction correct for the multiplexers (an ``info["correct"]`` flag), mean reward for other
single-step environments, mean steps per exploit problem for multi-step ones.

An environment is multi-step or single-step for the whole run: its ``multi_step`` attribute
says which, and without one the first ten explore problems decide (multi-step when any of them
takes more than one step). A multi-step curve records steps and nothing else, even for an
exploit problem that happens to end in one step.

The shipped multiplexers run compiled whole (:meth:`mrcps.xcs.system.XCS.run_multiplexer`) when
numba is installed; every other environment, and the multiplexers without numba, run step by
step through the environment's ``reset``/``step``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from mrcps.xcs.params import XCSParams
from mrcps.xcs.system import XCS

__all__ = ["XCSRun", "run_xcs"]

_DECIDE = 10  # explore problems that decide single- or multi-step when the environment does not say
_EPS_CHECK = 100  # explore problems after which the reward scale is checked against epsilon_0


@dataclass
class XCSRun:
    """A finished run: the performance curve, the final system, and the measure per exploit problem."""

    performance: list[tuple[int, float]]
    measure: str
    xcs: XCS
    series: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))


def _episode(
    xcs: XCS, env: Any, explore: bool, seed: int | None, p_explr: float = 1.0
) -> tuple[float, int, bool | None, float, float]:
    """One problem; returns (total reward, steps, correct flag if reported, lowest and highest reward)."""
    obs, _ = env.reset(seed=seed)
    prev_set, prev_reward, prev_sigma = None, 0.0, 0
    total, steps, correct = 0.0, 0, None
    low, high = np.inf, -np.inf
    while True:
        sigma = xcs.situation(obs)
        # pure exploration needs the prediction array only to pass a value back (multi-step)
        a, a_set, pa = xcs.act(
            sigma,
            explore,
            p_explr if explore else 0.0,
            want_prediction=not explore or p_explr < 1.0 or prev_set is not None,
        )
        obs, reward, terminated, truncated, info = env.step(a)
        r = float(reward)
        total += r
        low, high = min(low, r), max(high, r)
        steps += 1
        if "correct" in info:
            correct = bool(info["correct"])
        if explore:
            if prev_set is not None:
                xcs.update_set(prev_set, prev_reward + xcs.p.gamma * float(np.nanmax(pa)))
                xcs.run_ga(prev_set, prev_sigma)
            if terminated or truncated:
                xcs.update_set(a_set, r)
                xcs.run_ga(a_set, sigma)
            prev_set, prev_reward, prev_sigma = a_set, r, sigma
        xcs.t += 1 if explore else 0
        if terminated or truncated:
            return total, steps, correct, low, high


def _multi_step(env: Any) -> bool | None:
    flag = getattr(env, "multi_step", None)
    if flag is None:
        flag = getattr(getattr(env, "unwrapped", None), "multi_step", None)
    return None if flag is None else bool(flag)


def _eps_warning(p: XCSParams, low: float, high: float) -> str | None:
    span = high - low
    if not np.isfinite(span) or span <= 0 or p.epsilon_0 <= 0.05 * span:
        return None
    return (
        f"warning: rewards span {span:g} but epsilon_0 is {p.epsilon_0:g} (over 5 % of it): every classifier "
        f"counts as accurate and XCS will not learn; try --param epsilon_0={span / 100:g} (1 % of the span)"
    )


def run_xcs(
    env: Any,
    problems: int,
    *,
    seed: int = 0,
    population: int | None = None,
    params: XCSParams | None = None,
    window: int = 50,
    every: int = 50,
    progress: Callable[[int], None] | None = None,
    warn: Callable[[str], None] | None = None,
    xcs: XCS | None = None,
    learn: bool = True,
) -> XCSRun:
    """Run ``problems`` explore problems, each followed by an exploit problem.

    Args:
        env: an environment (see :mod:`mrcps.xcs.envs`).
        problems: explore problems.
        seed: one seed gives one run (XCS and the environment are seeded from it).
        population: N (default: the parameters').
        window: exploit problems in the moving window.
        every: record the window's value every this many explore problems.
        progress: called with the number of problems just finished (1, or a compiled block's).
        warn: called with a one-line warning (rewards on a scale ``epsilon_0`` does not fit).
        xcs: continue this system (e.g. a population read back) instead of a new one.
        learn: False runs exploit problems only (evaluating a population, which stays as it is).
    """
    p = params or (xcs.p if xcs is not None else XCSParams())
    if population is not None:
        p = replace(p, N=population)
    n = int(env.observation_space.n) if np.ndim(env.observation_space.n) == 0 else int(np.prod(env.observation_space.n))
    if xcs is None:
        xcs = XCS(n, int(env.action_space.n), p, seed=seed)
    else:
        xcs.p = p
    from mrcps.xcs.envs import MultiplexerEnv

    if learn and isinstance(env, MultiplexerEnv) and XCS.FAST is not None:
        return _run_compiled(xcs, env, problems, window, every, progress, warn)
    seeds = np.random.default_rng(seed + 1).integers(0, 2**31, size=2)
    multi = _multi_step(env)
    values: list[tuple[int, float, bool | None]] = []  # per exploit problem: steps, total reward, correct
    low, high = np.inf, -np.inf
    seeded = False
    for i in range(problems):
        if learn:
            # the environment is seeded once, by the first reset; later resets continue its stream
            _, explore_steps, _, lo, hi = _episode(
                xcs, env, True, None if seeded else int(seeds[0]), p.p_explr if multi else 1.0
            )
            seeded = True
            low, high = min(low, lo), max(high, hi)
            if multi is None and (explore_steps > 1 or i + 1 >= _DECIDE):
                multi = explore_steps > 1
            if warn is not None and i + 1 == min(_EPS_CHECK, problems):
                message = _eps_warning(p, low, high)
                if message:
                    warn(message)
        total, steps, correct, _, _ = _episode(xcs, env, False, None if seeded else int(seeds[0]))
        seeded = True
        values.append((steps, total, correct))
        if progress is not None:
            progress(1)
    if multi is None:
        multi = any(s > 1 for s, _, _ in values)
    if multi:
        measure, series = "steps", [float(s) for s, _, _ in values]
    elif values and all(c is not None for _, _, c in values):
        measure, series = "fraction correct", [float(bool(c)) for _, _, c in values]
    else:
        measure, series = "reward", [t for _, t, _ in values]
    values_arr = np.asarray(series, dtype=float)
    return XCSRun(_curve(values_arr, window, every), measure, xcs, values_arr)


def _curve(series: np.ndarray, window: int, every: int) -> list[tuple[int, float]]:
    """The moving mean over ``window`` exploit problems at every ``every``-th problem and the last."""
    cum = np.concatenate([[0.0], np.cumsum(series)])
    ends = sorted({*range(every, len(series) + 1, every), len(series)} - {0})
    return [(e, float((cum[e] - cum[max(0, e - window)]) / (e - max(0, e - window)))) for e in ends]


def _run_compiled(
    xcs: XCS,
    env: Any,
    problems: int,
    window: int,
    every: int,
    progress: Callable[[int], None] | None,
    warn: Callable[[str], None] | None,
) -> XCSRun:
    if warn is not None:
        message = _eps_warning(xcs.p, 0.0, float(env.reward))
        if message:
            warn(message)
    flags = np.zeros(problems, dtype=np.int8)
    block = max(1, min(every, 1000))
    done = 0
    while done < problems:
        k = min(block, problems - done)
        flags[done : done + k] = xcs.run_multiplexer(k, env.address_bits, env.reward)
        done += k
        if progress is not None:
            progress(k)
    series = flags.astype(float)
    return XCSRun(_curve(series, window, every), "fraction correct", xcs, series)

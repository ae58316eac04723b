"""Running XCS on an environment: explore and exploit problems alternating (Wilson 1995).

An explore problem learns (random actions in single-step problems; in multi-step ones a random
action with probability ``p_explr``, the best otherwise);
an exploit problem takes the best action and does not learn. Performance is recorded over a
moving window of 50 exploit problems: fraction correct for the multiplexers (an ``info["correct"]``
flag), mean reward for other single-step environments, mean steps per episode for multi-step ones.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from mrcps.xcs.params import XCSParams
from mrcps.xcs.system import XCS

__all__ = ["XCSRun", "run_xcs"]


@dataclass
class XCSRun:
    """A finished run: the performance curve and the final system."""

    performance: list[tuple[int, float]]
    measure: str
    xcs: XCS


def _episode(
    xcs: XCS, env: Any, explore: bool, seed: int | None, p_explr: float = 1.0
) -> tuple[float, int, bool | None]:
    """One problem; returns (total reward, steps, correct flag if reported)."""
    obs, _ = env.reset(seed=seed)
    prev_set, prev_reward, prev_sigma = None, 0.0, 0
    total, steps, correct = 0.0, 0, None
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
        total += float(reward)
        steps += 1
        if "correct" in info:
            correct = bool(info["correct"])
        if explore:
            if prev_set is not None:
                xcs.update_set(prev_set, prev_reward + xcs.p.gamma * float(np.nanmax(pa)))
                xcs.run_ga(prev_set, prev_sigma)
            if terminated or truncated:
                xcs.update_set(a_set, float(reward))
                xcs.run_ga(a_set, sigma)
            prev_set, prev_reward, prev_sigma = a_set, float(reward), sigma
        xcs.t += 1 if explore else 0
        if terminated or truncated:
            return total, steps, correct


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
) -> XCSRun:
    """Run ``problems`` explore problems, each followed by an exploit problem.

    Args:
        env: a Gymnasium environment (MultiBinary observations, Discrete actions).
        problems: explore problems.
        seed: one seed gives one run (XCS and the environment are seeded from it).
        population: N (default: the parameters').
        window: exploit problems in the moving window.
        every: record the window's value every this many explore problems.
    """
    p = params or XCSParams()
    if population is not None:
        from dataclasses import replace

        p = replace(p, N=population)
    n = int(env.observation_space.n) if np.ndim(env.observation_space.n) == 0 else int(np.prod(env.observation_space.n))
    xcs = XCS(n, int(env.action_space.n), p, seed=seed)
    seeds = np.random.default_rng(seed + 1).integers(0, 2**31, size=2 * problems + 2)
    recent: deque[float] = deque(maxlen=window)
    curve: list[tuple[int, float]] = []
    measure = "reward"
    multi = False  # multi-step problems explore with p_explr, single-step ones always
    for i in range(problems):
        # the environment is seeded once, by the first reset; later resets continue its stream
        _, explore_steps, _ = _episode(xcs, env, True, int(seeds[0]) if i == 0 else None, p.p_explr if multi else 1.0)
        multi = multi or explore_steps > 1
        total, steps, correct = _episode(xcs, env, False, None)
        if correct is not None:
            measure, value = "fraction correct", float(correct)
        elif steps > 1:
            measure, value = "steps", float(steps)
        else:
            value = total
        recent.append(value)
        if (i + 1) % every == 0 or i + 1 == problems:
            curve.append((i + 1, float(np.mean(recent))))
        if progress is not None:
            progress(i)
    return XCSRun(curve, measure, xcs)

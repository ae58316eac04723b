"""XCS parameters, named as in Butz & Wilson, "An algorithmic description of XCS" (2002).

The defaults are those of their multiplexer experiments (Wilson 1995): N 400 (800 for the
11-multiplexer, set by the caller), β 0.2, α 0.1, ε0 10 (1 % of the 1,000 reward), ν 5,
γ 0.71, θ_GA 25, χ 0.8, μ 0.04, θ_del 20, δ 0.1, θ_sub 20, P# 0.33, p_I 10, ε_I 0, F_I 0.01,
p_explr 0.5 (multi-step explore trials), θ_mna = the number of actions, GA subsumption and
action-set subsumption on.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["XCSParams"]


@dataclass(frozen=True)
class XCSParams:
    """The parameters of XCS (Butz & Wilson 2002, section 2.3)."""

    N: int = 400
    beta: float = 0.2
    alpha: float = 0.1
    epsilon_0: float = 10.0
    nu: float = 5.0
    gamma: float = 0.71
    theta_GA: int = 25
    chi: float = 0.8
    mu: float = 0.04
    theta_del: int = 20
    delta: float = 0.1
    theta_sub: int = 20
    P_hash: float = 0.33
    p_I: float = 10.0
    epsilon_I: float = 0.0
    F_I: float = 0.01
    p_explr: float = 0.5
    theta_mna: int | None = None
    do_GA_subsumption: bool = True
    do_action_set_subsumption: bool = True

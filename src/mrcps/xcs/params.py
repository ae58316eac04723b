"""XCS parameters, named as in Butz & Wilson, "An algorithmic description of XCS" (2002).

:data:`PRESETS` ``"butz-wilson"`` is the published configuration of their multiplexer
experiments (Wilson 1995): N 400 (800 for the 11-multiplexer, 2,000 for the 20-multiplexer,
set by the caller), β 0.2, α 0.1, ε0 10 (1 % of the 1,000 reward), ν 5, γ 0.71, θ_GA 25, χ 0.8
two-point crossover, μ 0.04, θ_del 20, δ 0.1, θ_sub 20, P# 0.33, p_I 10, ε_I 0, F_I 0.01,
p_explr 0.5 (multi-step explore trials), θ_mna = the number of actions, roulette-wheel
selection, GA subsumption and action-set subsumption on.

The defaults of :class:`XCSParams` (the ``"default"`` preset, what ``mrcps xcs`` runs) change three
things, each after a paper and measured on the multiplexers (``docs/paper.md``, "XCS"):

- ``selection="tournament"``: tournament selection of the parents, each microclassifier of the
  action set entering with probability τ = 0.4 and the highest fitness per microclassifier
  winning (Butz, Sastry & Goldberg, "Strong, stable, and reliable fitness pressure in XCS due
  to tournament selection", 2005), instead of the roulette wheel;
- ``crossover="uniform"``: uniform crossover, each position swapped with probability 1/2 (as
  in Butz, Sastry & Goldberg 2005), instead of two-point crossover;
- ``do_action_set_subsumption=False``: action-set subsumption is optional in Butz & Wilson
  (2002); it absorbs accurate specific classifiers into one more general subsumer, and on the
  multiplexers here it delays the point after which no exploit problem fails.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from typing import Any

from mrcps.errors import ConfigError

__all__ = ["PRESETS", "XCSParams", "parse_param"]

_CROSSOVERS = ("uniform", "two-point")
_SELECTIONS = ("tournament", "roulette")


@dataclass(frozen=True)
class XCSParams:
    """The parameters of XCS (Butz & Wilson 2002, section 2.3), plus the two variants' switches.

    Raises:
        ConfigError: a value out of its range (named in the message).
    """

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
    do_action_set_subsumption: bool = False
    crossover: str = "uniform"
    selection: str = "tournament"
    tau: float = 0.4

    def __post_init__(self) -> None:
        probabilities = ("beta", "alpha", "gamma", "chi", "mu", "delta", "P_hash", "p_explr")
        for name in probabilities:
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ConfigError(f"XCS parameter {name} must be in [0, 1], got {v}")
        if not 0.0 < self.tau <= 1.0:
            raise ConfigError(f"XCS parameter tau must be in (0, 1], got {self.tau}")
        if self.beta == 0.0:
            raise ConfigError("XCS parameter beta must be > 0")
        if self.N < 1:
            raise ConfigError(f"XCS parameter N must be >= 1, got {self.N}")
        for name in ("epsilon_0", "nu", "F_I"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"XCS parameter {name} must be > 0, got {getattr(self, name)}")
        for name in ("theta_GA", "theta_del", "theta_sub"):
            if getattr(self, name) < 0:
                raise ConfigError(f"XCS parameter {name} must be >= 0, got {getattr(self, name)}")
        if self.epsilon_I < 0:
            raise ConfigError(f"XCS parameter epsilon_I must be >= 0, got {self.epsilon_I}")
        if self.theta_mna is not None and self.theta_mna < 1:
            raise ConfigError(f"XCS parameter theta_mna must be >= 1, got {self.theta_mna}")
        if self.crossover not in _CROSSOVERS:
            raise ConfigError(
                f"XCS parameter crossover must be one of {', '.join(_CROSSOVERS)}, got {self.crossover!r}"
            )
        if self.selection not in _SELECTIONS:
            raise ConfigError(
                f"XCS parameter selection must be one of {', '.join(_SELECTIONS)}, got {self.selection!r}"
            )


PRESETS: dict[str, XCSParams] = {
    "default": XCSParams(),
    "butz-wilson": XCSParams(crossover="two-point", selection="roulette", do_action_set_subsumption=True),
}


def _convert(name: str, kind: Any, text: str) -> Any:
    t = text.strip()
    if kind is bool or kind == "bool":
        low = t.lower()
        if low in ("1", "true", "yes", "on"):
            return True
        if low in ("0", "false", "no", "off"):
            return False
        raise ConfigError(f"--param {name}: expected true or false, got {text!r}")
    if kind in (int, "int", "int | None"):
        if kind == "int | None" and t.lower() in ("none", ""):
            return None
        try:
            return int(t)
        except ValueError:
            raise ConfigError(f"--param {name}: expected an integer, got {text!r}") from None
    if kind in (float, "float"):
        try:
            v = float(t)
        except ValueError:
            raise ConfigError(f"--param {name}: expected a number, got {text!r}") from None
        if not math.isfinite(v):
            raise ConfigError(f"--param {name}: expected a finite number, got {text!r}")
        return v
    return t


def parse_param(base: XCSParams, assignments: list[str]) -> XCSParams:
    """``base`` with ``NAME=VALUE`` assignments applied (names as the fields of :class:`XCSParams`).

    Raises:
        ConfigError: a malformed assignment, an unknown name, or a bad value (one line, naming it).
    """
    kinds = {f.name: f.type for f in fields(XCSParams)}
    changes: dict[str, Any] = {}
    for item in assignments:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep:
            raise ConfigError(f"--param {item!r}: expected NAME=VALUE")
        if name not in kinds:
            raise ConfigError(f"--param {name}: unknown XCS parameter (known: {', '.join(kinds)})")
        changes[name] = _convert(name, kinds[name], text)
    return dataclasses.replace(base, **changes)

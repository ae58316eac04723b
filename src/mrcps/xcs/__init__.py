"""XCS, the accuracy-based classifier system (Wilson 1995; Butz & Wilson 2002), on mrcps's matcher.

The public names are exported here (``from mrcps.xcs import XCS``), each imported from its module
the first time it is used, so importing the package imports none of its modules. A name that needs
an optional extra (``xcs``: :mod:`~mrcps.xcs.gym_envs`) imports it only when used.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from mrcps._exports import lazy_exports

if TYPE_CHECKING:
    from mrcps.xcs.classifier_set import ClassifierSet
    from mrcps.xcs.envs import WOODS2, Binary, Discrete, MultiplexerEnv, Woods2Env, make_env
    from mrcps.xcs.gym_envs import MRCWorldGymEnv, MultiplexerGymEnv, OneCommandPerStep
    from mrcps.xcs.params import PRESETS, XCSParams, parse_param
    from mrcps.xcs.population import read_population, write_population
    from mrcps.xcs.runner import XCSRun, run_xcs
    from mrcps.xcs.system import XCS

#: per module, the public names it defines
_EXPORTS: dict[str, tuple[str, ...]] = {
    "system": ("XCS",),
    "classifier_set": ("ClassifierSet",),
    "params": ("PRESETS", "XCSParams", "parse_param"),
    "envs": ("WOODS2", "Binary", "Discrete", "MultiplexerEnv", "Woods2Env", "make_env"),
    "population": ("read_population", "write_population"),
    "runner": ("XCSRun", "run_xcs"),
    "gym_envs": ("MRCWorldGymEnv", "MultiplexerGymEnv", "OneCommandPerStep"),
}

__all__ = [
    "PRESETS",
    "WOODS2",
    "XCS",
    "Binary",
    "ClassifierSet",
    "Discrete",
    "MRCWorldGymEnv",
    "MultiplexerEnv",
    "MultiplexerGymEnv",
    "OneCommandPerStep",
    "Woods2Env",
    "XCSParams",
    "XCSRun",
    "make_env",
    "parse_param",
    "read_population",
    "run_xcs",
    "write_population",
]

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

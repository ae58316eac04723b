"""mrcps: production systems for multi-robot control.

The engine of "Production Systems for Multi-Robot Control: A Tutorial": productions
``condition(s)/action`` over {0,1,*} matched in parallel against a message list of
at most ``m`` distinct ``n``-bit messages, rebuilt every step.

Examples:
    >>> import mrcps
    >>> ps = mrcps.parse_rules("00011 / 10000\\n10000 / 10001\\n")
    >>> run = mrcps.ProductionSystem(ps).run(["00011"])
    >>> run.finish().end
    'halt'
"""

import importlib.abc
import importlib.machinery
import sys
from types import ModuleType as _ModuleType
from typing import Any as _Any

from mrcps.analysis.check import CheckReport, check_productions
from mrcps.analysis.cover import CoverResult, covers
from mrcps.analysis.passthrough import expand_passthrough
from mrcps.errors import ConfigError, FeedError, MessageError, MrcpsError, RuleSyntaxError, WidthError
from mrcps.matching import ArrayMatcher, HashMatcher, ReferenceMatcher, make_matcher
from mrcps.message_list import MessageList
from mrcps.production import Condition, Production, ProductionSet
from mrcps.rulefile import format_rules, load_rules, parse_rules
from mrcps.selection import POLICIES
from mrcps.system import ProductionSystem, Run
from mrcps.trace import EndRecord, StepRecord, write_jsonl
from mrcps.world import Feed, OutsideWorld, Silence

__version__ = "0.1.0"

#: The Gymnasium environments ``import mrcps`` registers: id → (entry point, keyword arguments,
#: ``max_episode_steps``). The entry points are strings, loaded only when made, so registering
#: imports neither the environments (a layer above the core) nor PettingZoo.
GYM_ENVS: dict[str, tuple[str, dict[str, _Any], int]] = {
    "mrcps/Clyde-v0": ("mrcps.xcs.gym_envs:MRCWorldGymEnv", {"scenario": "clyde"}, 200),
    **{f"mrcps/Mux{n}-v0": ("mrcps.xcs.gym_envs:MultiplexerGymEnv", {"bits": n}, 1) for n in (6, 11, 20, 37)},
}


def register_envs() -> list[str]:
    """Register :data:`GYM_ENVS` with Gymnasium (again: a no-op) and return their ids.

    ``import mrcps`` does it already when Gymnasium is, or later gets, imported (as ``ale_py``
    does), so ``gymnasium.make("mrcps/Clyde-v0")`` works after ``import mrcps``.

    Raises:
        ImportError: Gymnasium is not installed (``pip install 'mrcps[xcs]'``).
    """
    import gymnasium

    for env_id, (entry_point, kwargs, steps) in GYM_ENVS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point, kwargs=kwargs, max_episode_steps=steps)
    return list(GYM_ENVS)


class _RegisterOnGymnasiumImport(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Registers :data:`GYM_ENVS` right after ``gymnasium`` is imported, so that ``import mrcps``
    neither pays for importing Gymnasium nor needs it installed."""

    def __init__(self) -> None:
        self.loader: importlib.abc.Loader | None = None

    def find_spec(self, name: str, path: _Any = None, target: _Any = None) -> importlib.machinery.ModuleSpec | None:
        if name != "gymnasium":
            return None
        sys.meta_path.remove(self)
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is None or spec.loader is None:
            return spec
        self.loader, spec.loader = spec.loader, self
        return spec

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> _ModuleType | None:
        # self.loader is set by find_spec, before the import system calls this
        return None if self.loader is None else self.loader.create_module(spec)

    def exec_module(self, module: _ModuleType) -> None:
        if self.loader is None:
            return
        if module.__spec__ is not None:
            module.__spec__.loader = self.loader
        module.__loader__ = self.loader
        self.loader.exec_module(module)
        register_envs()


if sys.modules.get("gymnasium") is not None:
    register_envs()
elif not any(isinstance(f, _RegisterOnGymnasiumImport) for f in sys.meta_path):
    sys.meta_path.insert(0, _RegisterOnGymnasiumImport())

__all__ = [
    "GYM_ENVS",
    "POLICIES",
    "ArrayMatcher",
    "CheckReport",
    "Condition",
    "ConfigError",
    "CoverResult",
    "EndRecord",
    "Feed",
    "FeedError",
    "HashMatcher",
    "MessageError",
    "MessageList",
    "MrcpsError",
    "OutsideWorld",
    "Production",
    "ProductionSet",
    "ProductionSystem",
    "ReferenceMatcher",
    "RuleSyntaxError",
    "Run",
    "Silence",
    "StepRecord",
    "WidthError",
    "__version__",
    "check_productions",
    "covers",
    "expand_passthrough",
    "format_rules",
    "load_rules",
    "make_matcher",
    "parse_rules",
    "register_envs",
    "write_jsonl",
]

"""Internal: the lazy public names of mrcps's subpackages (PEP 562).

A subpackage lists its public names by the module that defines them; :func:`lazy_exports` gives it
the module ``__getattr__`` and ``__dir__`` that import a name's module the first time the name is
asked for. So ``import mrcps.sim`` imports nothing more than the package (no optional extra, no
import cycle between a package and its modules), while ``from mrcps.sim import Simulation`` works.

Examples:
    >>> import mrcps.sim
    >>> mrcps.sim.Simulation.__module__
    'mrcps.sim.simulation'
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["lazy_exports"]


def lazy_exports(
    package: str, modules: Mapping[str, tuple[str, ...]]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package``, exporting each module's names.

    Args:
        package: the subpackage's ``__name__``.
        modules: per module of the package (its name in the package), the public names it defines.

    Raises:
        ValueError: a name listed for two modules, or named as one of the package's modules (once
            that module is imported, the package's attribute is the module, not the name).
    """
    where: dict[str, str] = {}
    for module, names in modules.items():
        for name in names:
            if name in where:
                raise ValueError(f"{package}: {name} is exported from both {where[name]} and {module}")
            if name in modules:
                raise ValueError(f"{package}: {name} names a module of the package: it cannot be exported")
            where[name] = module

    def __getattr__(name: str) -> Any:
        module = where.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{module}"), name)
        setattr(sys.modules[package], name, value)  # asked once: later lookups find it at once
        return value

    def __dir__() -> list[str]:
        return sorted({*vars(sys.modules[package]), *where})

    return __getattr__, __dir__

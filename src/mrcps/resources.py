"""Internal: files shipped with mrcps: the examples (programs, feeds, scenarios)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["example_path"]


def example_path(name: str) -> Path:
    """Path of a shipped example: inside the installed package, or in the source tree's ``examples/``.

    Raises:
        FileNotFoundError: when it is not there.
    """
    here = Path(__file__).resolve().parent
    for base in (here / "examples", here.parents[1] / "examples"):
        if (base / name).exists():
            return base / name
    raise FileNotFoundError(f"example {name!r} is not installed")

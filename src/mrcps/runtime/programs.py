"""The robots' programs a supervisor sends: the files each was read from, checked before the run.

A robot processor is sent its program files' text in the welcome (it compiles them itself), so a
remote robot must run a program read from files; a program combined from several files names
them joined with ``+``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mrcps.errors import ConfigError
from mrcps.rulefile import read_rule_text

__all__ = ["ProgramFiles", "program_files"]


class ProgramFiles:
    """Each robot's program files, checked once; their text read again for each welcome.

    Args:
        specs: the robots' specs, robot 1 first.
        sets: their compiled production sets, robot 1 first.

    Raises:
        ConfigError: a robot's program is not read from files (:func:`program_files`), or it has
            no productions.
    """

    def __init__(self, specs: Sequence[Any], sets: Sequence[Any]) -> None:
        self._files = [program_files(spec) for spec in specs]
        for spec, ps in zip(specs, sets, strict=True):
            if spec.controller == "program" and not len(ps):
                path = getattr(spec.program, "path", "?")
                raise ConfigError(
                    f"robot {spec.name}: program {path}: no productions (a production set has one or more)"
                )

    def files(self, k: int) -> list[str]:
        """The files robot ``k``'s program was read from."""
        return list(self._files[k - 1])

    def texts(self, k: int) -> list[str]:
        """The text of robot ``k``'s program files, read now (what its welcome sends)."""
        return [read_rule_text(p) for p in self._files[k - 1]]


def program_files(spec: Any) -> list[str]:
    """The files a robot's program was read from (combined programs join their paths with ``+``).

    Raises:
        ConfigError: a part is not a file (a ``+`` in a file name cannot be told from a combination),
            a program not read from a file, or a robot without a program.
    """
    program = getattr(spec, "program", None)
    if getattr(spec, "controller", "program") != "program":
        raise ConfigError(
            f"robot {spec.name} runs the {spec.controller!r} controller: remote robot processors run programs only"
        )
    if program is None or str(program.path).startswith("<"):
        where = "none" if program is None else program.path
        raise ConfigError(
            f"robot {spec.name}: its program was not read from a file ({where}): a robot processor is sent "
            "its program files' text"
        )
    parts = str(program.path).split("+")
    for part in parts:
        if not Path(part).is_file():
            raise ConfigError(
                f"robot {spec.name}: program path {program.path!r}: {part!r} is not a file "
                "(a '+' joins combined programs and cannot appear in a program file's name)"
            )
    return parts

"""Internal: helpers shared by every command-line module: one vocabulary of options, output files,
progress bars, curves, and what an interrupted run has measured.

**One vocabulary** (issue 13): the same idea has the same option name, unit and validation in
every subcommand. The ``argparse`` types below refuse bad values while the arguments are parsed,
so a refusal comes before any work and before anything else reaches stderr:

=====================  ==========================================================
``--steps N``          :func:`steps`: an integer >= 0
``--seed S``           :func:`seed`: an integer >= 0 (default: the file's seed, else 0)
``--…-timeout S``      :func:`seconds`: a finite number of seconds > 0
counts                 :func:`count` (>= 0), :func:`positive` (>= 1), :func:`bounded`
numbers                :func:`number`: a finite number
output files           :func:`output_path`: the directory exists (never created), the
                       extension is one the command writes
input files            :func:`input_file`: a regular file of bounded size
=====================  ==========================================================

:func:`add_seed`, :func:`add_steps` add the shared options with their shared help.

Part of the cli layer (``mrcps.cli``, ``mrcps.bench`` and the ``*/cli.py`` modules; see
``docs/paper.md``, "Layers"): library code never imports it.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NoReturn, TextIO

from mrcps.errors import ConfigError
from mrcps.files import file_size
from mrcps.limits import MAX_FILE_BYTES

__all__ = [
    "OneLineParser",
    "add_seed",
    "add_steps",
    "bounded",
    "count",
    "discard_reporters",
    "existing_dir",
    "input_file",
    "interrupted",
    "number",
    "on_interrupt",
    "open_output",
    "output_path",
    "positive",
    "progress_bar",
    "seconds",
    "seed",
    "stable_json",
    "steps",
    "write_output",
]


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose usage errors are one line on stderr (exit 2), naming the command."""

    def error(self, message: str) -> NoReturn:
        """Print ``PROG: error: MESSAGE (see PROG --help)`` and exit with status 2."""
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:  # not an integer, or one of more digits than int() converts
        raise argparse.ArgumentTypeError(f"expected an integer, got {_cut(text)!r}") from None


def _cut(text: str, limit: int = 40) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def count(text: str) -> int:
    """An integer >= 0 (an ``argparse`` type)."""
    value = _integer(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {value}")
    return value


def positive(text: str) -> int:
    """An integer >= 1 (an ``argparse`` type)."""
    value = _integer(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {value}")
    return value


def bounded(lo: int, hi: int, limit: str = "") -> Callable[[str], int]:
    """An ``argparse`` type: an integer in ``lo..hi`` (``limit`` names the documented limit)."""

    def parse(text: str) -> int:
        value = _integer(text)
        if value > hi and limit:
            raise argparse.ArgumentTypeError(f"{_cut(str(value))} is past the limit of {hi:,} ({limit})")
        if not lo <= value <= hi:
            named = f" ({limit})" if limit else ""
            raise argparse.ArgumentTypeError(f"expected an integer in {lo}..{hi}{named}, got {_cut(str(value))}")
        return value

    parse.__name__ = "integer"
    return parse


#: ``--steps``: an integer >= 0
steps = count


def seed(text: str) -> int:
    """A seed: an integer >= 0 (``numpy.random.SeedSequence`` takes no negative one)."""
    value = _integer(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {value}")
    return value


def number(text: str) -> float:
    """A finite number (an ``argparse`` type; ``nan`` and ``inf`` are refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {_cut(text)!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {_cut(text)!r}")
    return value


def seconds(text: str) -> float:
    """A timeout: a finite number of seconds > 0 (an ``argparse`` type)."""
    value = number(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a number of seconds > 0, got {_cut(text)!r}")
    return value


def output_path(*suffixes: str) -> Callable[[str], str]:
    """An ``argparse`` type for a file the command will write: its directory must exist (it is
    never created) and, when ``suffixes`` are given, its name must end with one of them.

    Checked while the arguments are parsed, so a bad path is refused before the run.
    """

    def parse(text: str) -> str:
        path = Path(text)
        shown = _cut(text, 300)
        if suffixes and path.suffix.lower() not in suffixes:
            raise argparse.ArgumentTypeError(f"{shown!r}: unsupported file type (expected {' or '.join(suffixes)})")
        parent = path.parent
        if not parent.is_dir():
            raise argparse.ArgumentTypeError(f"{shown!r}: the directory {_cut(str(parent), 300)!r} does not exist")
        if path.is_dir():
            raise argparse.ArgumentTypeError(f"{shown!r} is a directory")
        return text

    parse.__name__ = "output path"
    return parse


def input_file(text: str) -> str:
    """An ``argparse`` type: a regular file to read, of bounded size (``/dev/zero`` is refused, not read)."""
    try:
        size = file_size(text, "input file")
    except ConfigError as exc:  # the reason alone: argparse names the option
        raise argparse.ArgumentTypeError(f"{_cut(text, 300)!r}: {exc.reason}") from None
    if size > MAX_FILE_BYTES:
        raise argparse.ArgumentTypeError(f"{_cut(text, 300)!r} has more than {MAX_FILE_BYTES} bytes")
    return text


def existing_dir(text: str) -> str:
    """An ``argparse`` type: a directory that exists (output directories are never created)."""
    if not Path(text).is_dir():
        raise argparse.ArgumentTypeError(f"{_cut(text, 300)!r} is not an existing directory")
    return text


def add_seed(p: argparse.ArgumentParser, what: str = "the file's seed, else 0") -> None:
    """``--seed S``: an integer >= 0 (the one seed option of every subcommand)."""
    p.add_argument("--seed", type=seed, metavar="S", help=f"seed, an integer >= 0 (default: {what})")


def add_steps(p: argparse.ArgumentParser, default: int | None = None, what: str = "the scenario's") -> None:
    """``--steps N``: an integer >= 0 (the one step-count option of every subcommand)."""
    shown = what if default is None else str(default)
    p.add_argument("--steps", type=steps, default=default, metavar="N", help=f"steps to run (default: {shown})")


def stable_json(obj: Any) -> str:
    """``obj`` as one line of strict JSON (the stable ``--json`` output never holds ``NaN``).

    Raises:
        ConfigError: ``obj`` holds a number that is not finite (a judge returned ``nan``, say).
    """
    import json

    try:
        return json.dumps(obj, allow_nan=False)
    except ValueError:
        raise ConfigError("the result holds a number that is not finite (NaN or infinity): not written") from None


_reporters: list[Callable[[], None]] = []


def on_interrupt(report: Callable[[], None]) -> None:
    """Register what to print if the run is interrupted (Ctrl-C): the measurements so far."""
    _reporters.append(report)


def discard_reporters() -> None:
    """Forget the registered reporters (a command has finished)."""
    _reporters.clear()


def interrupted() -> None:
    """Run (and forget) the registered reporters: the command line's Ctrl-C handler calls this."""
    reporters = list(_reporters)
    _reporters.clear()
    for report in reporters:
        report()


def open_output(path: str | Path, option: str) -> TextIO:
    """Open ``path`` for writing (UTF-8) for the command-line option ``option``.

    Raises:
        ConfigError: it cannot be written, naming the option and the path.
    """
    try:
        return Path(path).open("w", encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{option}: cannot write {path}: {exc.strerror}") from None


def write_output(path: str | Path, text: str, option: str) -> None:
    """Write ``text`` to ``path`` for the option ``option``.

    Raises:
        ConfigError: it cannot be written.
    """
    with open_output(path, option) as f:
        f.write(text)


@contextmanager
def progress_bar(total: int, unit: str = "step") -> Iterator[Any]:
    """A progress bar on stderr, only when stderr is a terminal (and tqdm is installed); else ``None``."""
    bar = None
    if sys.stderr.isatty():
        try:
            from tqdm import tqdm

            bar = tqdm(total=total, file=sys.stderr, unit=unit, leave=False)
        except ImportError:
            bar = None
    try:
        yield bar
    finally:
        if bar is not None:
            bar.close()

"""Helpers shared by every command-line module: output files, progress bars, curves.

Part of the cli layer (``mrcps.cli``, ``mrcps.bench`` and the ``*/cli.py`` modules; see
``docs/paper.md``, "Layers"): library code never imports it.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TextIO

from mrcps.errors import ConfigError

__all__ = ["curve_png", "open_output", "progress_bar", "write_output"]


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


def curve_png(
    curve: Sequence[float],
    path: str | Path,
    *,
    title: str = "payoff per episode",
    unit: str = "episodes",
    option: str = "--curve",
) -> None:
    """Draw a learning curve (one value per episode or per record) as a PNG (``render`` extra).

    Raises:
        ConfigError: Pillow is missing, or the file cannot be written.
    """
    try:
        from PIL import Image, ImageDraw
    except ImportError:
        raise ConfigError(f"{option} needs Pillow: pip install 'mrcps[render]'") from None
    w, h, pad = 480, 240, 30
    img = Image.new("RGB", (w, h), "white")
    d = ImageDraw.Draw(img)
    lo, hi = min([*curve, 0.0]), max([*curve, 1.0])
    span = (hi - lo) or 1.0
    pts = [
        (pad + i * (w - 2 * pad) / max(1, len(curve) - 1), h - pad - (v - lo) / span * (h - 2 * pad))
        for i, v in enumerate(curve)
    ]
    d.rectangle([pad, pad, w - pad, h - pad], outline=(0, 0, 0))
    if len(pts) > 1:
        d.line(pts, fill=(200, 40, 40), width=2)
    d.text((pad, 8), f"{title} ({len(curve)} {unit}): {lo:.1f} .. {hi:.1f}", fill=(0, 0, 0))
    try:
        img.save(path)
    except OSError as exc:
        raise ConfigError(f"{option}: cannot write {path}: {exc.strerror}") from None

"""Every figure the project draws, with matplotlib: learning curves, XCS curves, ``compare`` bars, trajectories.

One module so that every figure has axes with labels and units, a title that says what is
plotted, and the same file handling: PNG, SVG or PDF by the path's extension, and, asked for,
a CSV of the plotted numbers beside the figure (``OUT.png`` → ``OUT.csv``) so that they can be
plotted elsewhere. matplotlib is imported only when a figure is drawn (the ``render`` extra),
through its object-oriented :class:`~matplotlib.figure.Figure` (Agg, no display, no global
state).

* :func:`learning_curve`: ``mrcps learn``'s payoff per episode, one line per restart, with the
  validation points the best set was chosen on;
* :func:`xcs_curve`: ``mrcps xcs``'s moving-window performance (fraction correct, steps to
  food or reward, as the environment measures it) against explore problems;
* :func:`compare_bars`: ``mrcps compare``'s mean per metric and scenario, error bars one
  standard deviation over the seeds;
* :func:`trajectories`: ``mrcps sim --plot`` and ``mrcps replay --plot``, the robots' and
  occupants' paths and the events, from a trace.

The sim layer holds it because the trajectory plot is drawn from the sim's trace; learning
and xcs sit above sim and may import it (``docs/paper.md``, "Layers").
"""

from __future__ import annotations

import csv as csv_module
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from mrcps.errors import ConfigError

if TYPE_CHECKING:
    from mrcps.sim.render import TrajectoryPlot

__all__ = [
    "FORMATS",
    "compare_bars",
    "csv_beside",
    "learning_curve",
    "split_restarts",
    "trajectories",
    "xcs_curve",
]

#: the figure formats, by extension
FORMATS = (".png", ".svg", ".pdf")


def _figure(width: float, height: float, layout: Literal["constrained", "compressed"] = "constrained") -> Any:
    """A figure; ``layout="compressed"`` for one whose axes keep an equal aspect (the trajectory plot:
    a constrained layout leaves it too little room beside a long legend and clips the labels)."""
    try:
        from matplotlib.figure import Figure
    except ImportError:
        raise ConfigError("figures need matplotlib: pip install 'mrcps[render]'") from None
    return Figure(figsize=(width, height), layout=layout)


def check_figure_path(path: str | Path, option: str = "figure") -> Path:
    """``path`` if a figure can be written there: a known extension, an existing directory.

    Raises:
        ConfigError: another extension, or a directory that does not exist (never created).
    """
    p = Path(path)
    if p.suffix.lower() not in FORMATS:
        raise ConfigError(f"{option}: cannot write {path}: expected a {', '.join(FORMATS)} file")
    if not p.parent.is_dir():
        raise ConfigError(f"{option}: cannot write {path}: the directory {str(p.parent)!r} does not exist")
    return p


def csv_beside(path: str | Path) -> Path:
    """The CSV written beside a figure: ``OUT.png`` → ``OUT.csv``."""
    return Path(path).with_suffix(".csv")


def _save(fig: Any, path: str | Path, dpi: int) -> Path:
    p = check_figure_path(path)
    try:
        fig.savefig(p, dpi=dpi)
    except OSError as exc:
        raise ConfigError(f"cannot write {path}: {exc.strerror}") from None
    return p


def _write_csv(path: str | Path, header: Sequence[str], rows: Sequence[Sequence[object]]) -> Path:
    p = csv_beside(path)
    try:
        with p.open("w", newline="", encoding="utf-8") as f:
            w = csv_module.writer(f)
            w.writerow(header)
            w.writerows(rows)
    except OSError as exc:
        raise ConfigError(f"cannot write {p}: {exc.strerror}") from None
    return p


# --- learning ----------------------------------------------------------------------------------


def split_restarts(
    curve: Sequence[float], validation: Sequence[tuple[int, float]], restarts: int
) -> tuple[list[list[float]], list[list[tuple[int, float]]]]:
    """The joined curve of ``restarts`` restarts of equal length cut into one curve each, and the
    validation points cut where their episode numbers start again.

    Examples:
        >>> split_restarts([1, 2, 3, 4], [(1, 0.5), (2, 0.7), (1, 0.1)], 2)
        ([[1, 2], [3, 4]], [[(1, 0.5), (2, 0.7)], [(1, 0.1)]])
    """
    r = max(1, restarts)
    n = len(curve) // r
    curves = [list(curve[k * n : (k + 1) * n]) for k in range(r)]
    points: list[list[tuple[int, float]]] = [[]]
    for e, v in validation:
        if points[-1] and e <= points[-1][-1][0]:
            points.append([])
        points[-1].append((e, v))
    return curves, points


def learning_curve(
    curve: Sequence[float],
    path: str | Path,
    *,
    restarts: int = 1,
    validation: Sequence[tuple[int, float]] = (),
    scenario: str = "",
    csv: bool = False,
    dpi: int = 110,
) -> Path:
    """``mrcps learn``'s curve: payoff per training episode, one line per restart, and the
    mean payoff on the validation seeds as points.

    Raises:
        ConfigError: matplotlib is missing, or the file cannot be written.
    """
    check_figure_path(path)
    curves, points = split_restarts(curve, validation, restarts)
    fig = _figure(9.0, 4.2)
    ax = fig.add_subplot()
    colours = [f"C{k}" for k in range(len(curves))]
    for k, (c, colour) in enumerate(zip(curves, colours, strict=True)):
        ax.plot(np.arange(1, len(c) + 1), c, color=colour, lw=1.2, label=f"restart {k + 1}: training episodes")
        if k < len(points) and points[k]:
            e, v = zip(*points[k], strict=True)
            ax.plot(e, v, "o", color=colour, mec="black", mew=0.6, label=f"restart {k + 1}: validation (frozen set)")
    episodes = len(curves[0]) if curves else 0
    ax.set_xlabel("episode (within its restart)")
    ax.set_ylabel("payoff per episode (all robots)")
    where = f"{scenario}: " if scenario else ""
    ax.set_title(f"{where}learning curve, {len(curves)} restart{'s' * (len(curves) != 1)} × {episodes} episodes")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False)
    if csv:
        rows: list[list[object]] = [[k + 1, e + 1, "train", v] for k, c in enumerate(curves) for e, v in enumerate(c)]
        rows += [[k + 1, e, "validation", v] for k, ps in enumerate(points) for e, v in ps]
        _write_csv(path, ["restart", "episode", "kind", "payoff"], rows)
    return _save(fig, path, dpi)


# --- XCS ---------------------------------------------------------------------------------------

_MEASURE_AXIS = {
    "fraction correct": "fraction correct",
    "steps": "steps to food",
    "reward": "reward per problem",
}


def xcs_curve(
    performance: Sequence[tuple[int, float]],
    measure: str,
    path: str | Path,
    *,
    env: str = "",
    window: int = 50,
    optimum: float | None = None,
    csv: bool = False,
    dpi: int = 110,
) -> Path:
    """``mrcps xcs``'s curve: the measure averaged over the last ``window`` exploit problems,
    against the explore problems seen (``optimum``: the best possible value, dashed).

    Raises:
        ConfigError: matplotlib is missing, or the file cannot be written.
    """
    check_figure_path(path)
    fig = _figure(7.0, 4.0)
    ax = fig.add_subplot()
    if performance:
        x, y = zip(*performance, strict=True)
        ax.plot(x, y, "-o", ms=3, lw=1.4, label=measure)
    if optimum is not None:
        ax.axhline(optimum, color="0.4", ls="--", lw=1.0, label=f"optimum ({optimum:.3f})")
        ax.legend(fontsize="small", loc="best")
    ax.set_xlabel("explore problems")
    ax.set_ylabel(f"{_MEASURE_AXIS.get(measure, measure)} (mean of last {window} exploit problems)")
    if measure == "fraction correct":
        ax.set_ylim(0, 1.02)
    where = f"XCS on {env}: " if env else "XCS: "
    ax.set_title(f"{where}{measure} over explore problems")
    ax.grid(alpha=0.3)
    if csv:
        _write_csv(path, ["problems", measure], [list(p) for p in performance])
    return _save(fig, path, dpi)


# --- compare -----------------------------------------------------------------------------------


def compare_bars(
    rows: Sequence[Mapping[str, Any]],
    path: str | Path,
    *,
    metrics: Sequence[str] | None = None,
    csv: bool = False,
    dpi: int = 110,
) -> Path:
    """``mrcps compare``'s table as bars: one panel per metric, a bar per scenario at its mean
    over the seeds, the error bar one standard deviation.

    Args:
        rows: ``compare --json`` rows (``{"scenario", "seeds", "steps", "mean", "std"}``).
        metrics: the metrics drawn (default: every metric some scenario has non-zero).

    Raises:
        ConfigError: matplotlib is missing, or the file cannot be written.
    """
    check_figure_path(path)
    keys = list(rows[0]["mean"]) if rows else []
    shown = (
        list(metrics) if metrics is not None else [k for k in keys if any(r["mean"][k] or r["std"][k] for r in rows)]
    )
    shown = shown or keys[:1]
    cols = min(4, max(1, len(shown)))
    nrows = -(-len(shown) // cols)
    fig = _figure(3.2 * cols, 2.8 * nrows + 0.6)
    names = [r["scenario"] for r in rows]
    x = np.arange(len(rows))
    for i, k in enumerate(shown):
        ax = fig.add_subplot(nrows, cols, i + 1)
        ax.bar(x, [r["mean"][k] for r in rows], yerr=[r["std"][k] for r in rows], capsize=4,
               color=[f"C{j}" for j in range(len(rows))])  # fmt: skip
        ax.set_xticks(x, names, rotation=20, ha="right", fontsize="small")
        ax.set_title(k, fontsize="medium")
        ax.set_ylabel("count per run" if k not in ("payoff",) else "payoff per run", fontsize="small")
        ax.grid(axis="y", alpha=0.3)
    seeds = rows[0]["seeds"] if rows else 0
    steps = ", ".join(sorted({str(r["steps"]) for r in rows}))
    fig.suptitle(f"mean over {seeds} seeds ({steps} steps), error bars ±1 standard deviation")
    if csv:
        _write_csv(
            path,
            ["scenario", "seeds", "steps", "metric", "mean", "std"],
            [[r["scenario"], r["seeds"], r["steps"], k, r["mean"][k], r["std"][k]] for r in rows for k in keys],
        )
    return _save(fig, path, dpi)


# --- trajectories ------------------------------------------------------------------------------


def _scale_bar(ax: Any, span: float) -> None:
    """A scale bar of a round length (the animation's) at the bottom left of ``ax``, labelled in world units."""
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar  # type: ignore[import-untyped]

    from mrcps.sim.render import nice_length

    length = nice_length(span)
    bar = AnchoredSizeBar(ax.transData, length, f"{length:g} world units", "lower left", pad=0.5, borderpad=0.6,
                          sep=4, size_vertical=span / 250, frameon=True, fontproperties={"size": "small"})  # fmt: skip
    bar.patch.set_alpha(0.8)
    bar.set_gid("scale-bar")
    bar.set_zorder(6)
    bar.set_in_layout(False)  # inside the axes: the layout need not make room for it
    ax.add_artist(bar)


#: the trajectory plot's RGB colours, as the animation's
_KINDS = ("human", "duck", "rat", "elephant")


def trajectories(
    head: Mapping[str, Any], plot: TrajectoryPlot, path: str | Path, *, dpi: int = 110, csv: bool = False
) -> Path:
    """The trajectory plot of a run (from its trace): axes in world units, every robot's path with
    start (circle) and end (square) markers, the events on the paths (each kind in its colour and
    in the legend, a rat caught a magenta star), the occupants' paths faint, the quadrants dashed,
    a scale bar at the bottom left (:func:`mrcps.sim.render.nice_length`, as on the animation).

    Raises:
        ConfigError: matplotlib is missing, or the file cannot be written.
    """
    from mrcps.sim.render import COLOURS, EVENTS, robot_colour

    check_figure_path(path)
    arena, last = head["arena"], plot.last
    if last is None:
        raise ConfigError("no steps to plot")
    fig = _figure(8.6, 7.0, "compressed")
    ax = fig.add_subplot()
    ax.set_xlim(0, arena["width"])
    ax.set_ylim(0, arena["height"])
    ax.set_aspect("equal")
    ax.set_xlabel("x (world units)")
    ax.set_ylabel("y (world units)")
    first = last["step"] - len(plot.robots.points) + 1
    span = f"steps {first}–{last['step']}" if first > 0 else f"{last['step']} steps"
    ax.set_title(f"{head['scenario']}, seed {head['seed']}, {span}: robots' paths")
    gx, gy = arena["grid"]
    for i in range(1, gx):
        ax.axvline(i * arena["width"] / gx, color="0.75", lw=0.8, ls="--", zorder=0)
    for i in range(1, gy):
        ax.axhline(i * arena["height"] / gy, color="0.75", lw=0.8, ls="--", zorder=0)
    occupants = last["world"]["occupants"]
    if plot.occupant_x:
        xs, ys = np.array(plot.occupant_x, dtype=float), np.array(plot.occupant_y, dtype=float)
        kinds = np.array([o[0] for o in occupants])
        jump = 4 * max(arena.get("occupant_speed", 1.0), 1.0)  # a caught rat reappears elsewhere: no line across
        for kind in _KINDS:
            ids = np.flatnonzero(kinds == kind)
            colour = tuple(v / 255 for v in COLOURS[kind])
            alpha, lw = (0.45, 1.6) if kind == "elephant" else (0.18, 0.8)
            for n, i in enumerate(ids.tolist()):
                x, y = xs[:, i], ys[:, i]
                breaks = np.flatnonzero(np.hypot(np.diff(x), np.diff(y)) > jump) + 1
                x, y = np.insert(x, breaks, np.nan), np.insert(y, breaks, np.nan)
                label = ("Clyde (path)" if kind == "elephant" else f"{kind}s (paths)") if n == 0 else None
                ax.plot(x, y, color=colour, alpha=alpha, lw=lw, label=label, zorder=1)
            if len(ids):
                size = 60 if kind == "elephant" else 10
                ax.scatter(xs[-1, ids], ys[-1, ids], s=size, color=colour, alpha=0.7, zorder=2)
    trail = np.stack(plot.robots.points)  # (steps, robots, 2)
    for j in range(trail.shape[1]):
        colour = tuple(v / 255 for v in robot_colour(j + 1))
        label = f"robot {j + 1} ({head['names'][j]})" if j < 8 else None
        ax.plot(trail[:, j, 0], trail[:, j, 1], color=colour, lw=1.6, label=label, zorder=3)
        ax.plot(*trail[0, j], "o", ms=8, mfc="white", mec=colour, mew=2, zorder=4)
        ax.plot(*trail[-1, j], "s", ms=8, color=colour, mec="black", mew=0.8, zorder=4)
    ax.plot([], [], "o", ms=8, mfc="white", mec="0.3", mew=2, ls="none", label="start")
    ax.plot([], [], "s", ms=8, color="0.3", ls="none", label="end")
    style = {"rats": ("*", 13), "elephant_contacts": ("X", 10), "robot_collisions": ("P", 10)}
    for kind, (name, colour) in EVENTS.items():
        pts = [(e.x, e.y) for e in plot.log.events if e.kind == kind]
        if pts:
            marker, size = style["rats" if kind.startswith("rats") else kind]
            ex, ey = zip(*pts, strict=True)
            c = tuple(v / 255 for v in colour)
            ax.plot(ex, ey, marker, ms=size, color=c, mec="black", mew=0.6, ls="none", label=f"{name} ({len(pts)})",
                    zorder=5)  # fmt: skip
    _scale_bar(ax, max(arena["width"], arena["height"]))
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize="small", frameon=False)
    if csv:
        rows = [
            [first + t, j + 1, float(p[0]), float(p[1])] for t, step in enumerate(trail) for j, p in enumerate(step)
        ]
        _write_csv(path, ["step", "robot", "x", "y"], rows)
    return _save(fig, path, dpi)

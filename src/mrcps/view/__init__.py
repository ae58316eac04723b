"""A live web view of a run (issue 14): the arena, the shared list decoded, what fired, the metrics.

``mrcps view SCENARIO|TRACE|--connect ENDPOINT`` serves one page on 127.0.0.1
(:mod:`mrcps.view.server`, the ``view`` extra) that plays, pauses, steps and scrubs through the
frames (:mod:`mrcps.view.frames`) a source fills in (:mod:`mrcps.view.sources`): an in-process
simulation, a trace file, or the supervisor's list received over the network. The page's script
and style are package data (``static/``); nothing is fetched from elsewhere.

The public names are exported here (``from mrcps.view import serve``), each imported from its
module the first time it is used, so importing the package imports none of its modules. A name that
needs an optional extra (``view``: :mod:`~mrcps.view.server`) imports it only when used.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from mrcps._exports import lazy_exports

if TYPE_CHECKING:
    from mrcps.view.frames import frame_from_trace, frame_of, frame_of_list, header_of
    from mrcps.view.server import make_app, serve
    from mrcps.view.sources import FrameStore, ListSubscriber, simulate

#: per module, the public names it defines
_EXPORTS: dict[str, tuple[str, ...]] = {
    "frames": ("frame_from_trace", "frame_of", "frame_of_list", "header_of"),
    "sources": ("FrameStore", "ListSubscriber", "simulate"),
    "server": ("make_app", "serve"),
}

__all__ = [
    "FrameStore",
    "ListSubscriber",
    "frame_from_trace",
    "frame_of",
    "frame_of_list",
    "header_of",
    "make_app",
    "serve",
    "simulate",
]

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

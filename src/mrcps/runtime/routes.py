"""Routing by segment: which tags of the list each worker batch is sent, and whose keys sign it.

A worker batch is sent the segments its robots' programs read (computed once from the compiled
sets, :func:`mrcps.mrc.routing.reads`) and its robots' own; a robot that runs a program of its own
gets the whole list. The routes are kept until a session begins or ends.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from mrcps.mrc.routing import own_tags, reads, tag_count
from mrcps.mrc.tags import TagLayout
from mrcps.production import ProductionSet
from mrcps.runtime.sessions import SessionTable

__all__ = ["Route", "Routes"]


class Route(NamedTuple):
    """One worker batch's route: its robots (sorted), the tags they read (a mask over every tag) and
    the key each robot's frames are signed with."""

    batch: int
    robots: list[int]
    need: np.ndarray
    keys: dict[int, bytes]


class Routes:
    """The routes of every worker batch, kept until a session begins or ends.

    Args:
        layout: the system's tag layout.
        sets: each robot's compiled production set, robot 1 first.
        table: the session table (who is in which batch, with which key).
    """

    def __init__(self, layout: TagLayout, sets: Sequence[ProductionSet], table: SessionTable) -> None:
        self.layout, self.table = layout, table
        self._reads = [reads(ps, layout) for ps in sets]  # the tags each robot's program reads
        self._everything = np.ones(tag_count(layout), dtype=np.bool_)
        self._routes: list[Route] = []
        self._version = -1  # the session table's version the routes were made at

    def routes(self) -> list[Route]:
        """Per worker batch: its robots (live sessions, and free slots whose last session was in it,
        so a stalled processor answers and is told why), the tags their programs read, and the keys
        its frames are signed with."""
        table = self.table
        if self._version != table.version:
            members: dict[int, list[int]] = {}
            for k, session in table.live.items():
                members.setdefault(session.batch, []).append(k)
            for k, end in table.ended_sessions():
                if k not in table.live and k not in members.get(end.batch, ()):
                    members.setdefault(end.batch, []).append(k)
            signed = table.signed_keys()  # a live session's key, else the last ended one's
            routes = []
            for batch, robots in sorted(members.items()):
                need = own_tags(self.layout, robots)
                for k in robots:
                    live = table.get(k)
                    need |= self._everything if live is not None and live.own_program else self._reads[k - 1]
                routes.append(Route(batch, sorted(robots), need, {k: signed[k] for k in sorted(robots)}))
            self._routes, self._version = routes, table.version
        return self._routes

"""Documented size limits: anything larger is refused up front, naming the limit.

These bound what one process is asked to build (issue 13, "Resource bounds"); each is well
above what the paper's examples and the benchmarks use.
"""

from __future__ import annotations

__all__ = ["MAX_GRID", "MAX_POPULATION", "MAX_PRODUCTIONS", "MAX_ROBOTS", "MAX_WIDTH"]

#: robots in one multi-robot system (a scenario's ``count``s summed, ``mrcps tags --robots``)
MAX_ROBOTS = 4096
#: message width in bits (a rule file's ``width``, a payload plus its tags)
MAX_WIDTH = 1024
#: productions in one set
MAX_PRODUCTIONS = 10**6
#: quadrants along each side of a world's grid (``world.grid = [X, Y]``, each at most this)
MAX_GRID = 256
#: occupants of one kind in a world (``world.rats``, ``humans``, ...), and a learning population
MAX_POPULATION = 10**6

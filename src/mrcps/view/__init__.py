"""A live web view of a run (issue 14): the arena, the shared list decoded, what fired, the metrics.

``mrcps view SCENARIO|TRACE|--connect ENDPOINT`` serves one page on 127.0.0.1
(:mod:`mrcps.view.server`, the ``view`` extra) that plays, pauses, steps and scrubs through the
frames (:mod:`mrcps.view.frames`) a source fills in (:mod:`mrcps.view.sources`): an in-process
simulation, a trace file, or the supervisor's list received over the network. The page's script
and style are package data (``static/``); nothing is fetched from elsewhere.
"""

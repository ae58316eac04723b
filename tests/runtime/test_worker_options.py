"""A worker's options reach the robots it hosts."""

from __future__ import annotations

import io

from mrcps.runtime.protocol import Keys
from mrcps.runtime.transport import InProcessBus, InProcessTransport
from mrcps.runtime.worker import Worker


def test_a_workers_rejoin_timeout_is_each_hosted_robots() -> None:
    worker = Worker(InProcessTransport(InProcessBus()), Keys("w"), [1, 3], log=io.StringIO(), rejoin_timeout=2.5)
    assert sorted(worker.procs) == [1, 3]
    assert [p.rejoin_timeout for p in worker.procs.values()] == [2.5, 2.5]
    default = Worker(InProcessTransport(InProcessBus()), Keys("w"), [2], log=io.StringIO())
    assert default.procs[2].rejoin_timeout == 30.0

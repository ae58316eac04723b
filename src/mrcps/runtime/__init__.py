"""The distributed MRC runtime (paper figures 1 and 2): a supervisor and robot processors.

The supervisor holds the message list and the world; each robot processor holds its own
production set. Channel 1 carries the current list to every robot processor and its
postings back; channel 2 carries effector commands to the robot. The transport sits
behind :class:`~mrcps.runtime.transport.Transport`; Eclipse Zenoh is one implementation
(the ``distributed`` extra), an in-process bus another. The core never imports zenoh.

The public names are exported here (``from mrcps.runtime import Supervisor, InProcessBus``), each
imported from its module the first time it is used, so importing the package imports none of its
modules. A name that needs an optional extra (``distributed``:
:mod:`~mrcps.runtime.zenoh_transport`) imports it only when used.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from mrcps._exports import lazy_exports

if TYPE_CHECKING:
    from mrcps.runtime.checkpoint import CheckpointKey, read_checkpoint, write_checkpoint
    from mrcps.runtime.postings import RobotPosting, merge_postings
    from mrcps.runtime.processor import RobotProcessor
    from mrcps.runtime.protocol import MAX_FRAME, FrameError, Keys, robot_ids
    from mrcps.runtime.session import KeyPair
    from mrcps.runtime.supervisor import Supervisor
    from mrcps.runtime.transport import InProcessBus, InProcessTransport, Transport, key_matches
    from mrcps.runtime.users import read_users
    from mrcps.runtime.worker import HostedSet, Worker
    from mrcps.runtime.zenoh_transport import ZenohAuth, ZenohTransport, zenoh_config

#: per module, the public names it defines
_EXPORTS: dict[str, tuple[str, ...]] = {
    "supervisor": ("Supervisor",),
    "processor": ("RobotProcessor",),
    "worker": ("HostedSet", "Worker"),
    "transport": ("InProcessBus", "InProcessTransport", "Transport", "key_matches"),
    "protocol": ("MAX_FRAME", "FrameError", "Keys", "robot_ids"),
    "checkpoint": ("CheckpointKey", "read_checkpoint", "write_checkpoint"),
    "postings": ("RobotPosting", "merge_postings"),
    "session": ("KeyPair",),
    "users": ("read_users",),
    "zenoh_transport": ("ZenohAuth", "ZenohTransport", "zenoh_config"),
}

__all__ = [
    "MAX_FRAME",
    "CheckpointKey",
    "FrameError",
    "HostedSet",
    "InProcessBus",
    "InProcessTransport",
    "KeyPair",
    "Keys",
    "RobotPosting",
    "RobotProcessor",
    "Supervisor",
    "Transport",
    "Worker",
    "ZenohAuth",
    "ZenohTransport",
    "key_matches",
    "merge_postings",
    "read_checkpoint",
    "read_users",
    "robot_ids",
    "write_checkpoint",
    "zenoh_config",
]

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

"""The distributed MRC runtime (paper figures 1 and 2): a supervisor and robot processors.

The supervisor holds the message list and the world; each robot processor holds its own
production set. Channel 1 carries the current list to every robot processor and its
postings back; channel 2 carries effector commands to the robot. The transport sits
behind :class:`~mrcps.runtime.transport.Transport`; Eclipse Zenoh is one implementation
(the ``distributed`` extra), an in-process bus another. The core never imports zenoh.
"""

"""Runtime: compiled nodes, and a session that runs them frame by frame in one process.

A `Node` is the unit the transport will distribute: a kernel, its pools, the frames that enter
it (`inputs`) and leave it (`outputs`). `Node.step(k0, n)` runs base-rate samples k0 … k0+n-1.
It never knows where its input frames came from, so the same node runs in-process (here) or
behind zenoh publishers and subscribers.

`Session` compiles every node of a model and runs them as fast as possible: per frame, nodes
in dependency order, each input frame copied from the node that produced it.

The package: `schedule` (windows), `node` (a compiled node), `session` (all nodes in one
process), `listener` (what a run hands out), `tuning` (which changes a running node accepts).
"""
from .listener import Listener, Result
from .node import Node, RunFailure
from .schedule import Schedule, ticks
from .session import Session, resolve_signal, run_model

__all__ = ["Listener", "Node", "Result", "RunFailure", "Schedule", "Session",
           "resolve_signal", "run_model", "ticks"]

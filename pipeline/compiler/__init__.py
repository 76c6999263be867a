"""Compilation: one generated numba kernel per node (the analogue of building an xPC target).

For a node, the compiler

1. lays out every array the node needs in three pools (float64 `F`, int64 `I`, bool `B`):
   each block's `data()` constants and `state()`, one buffer per signal (the current sample of
   every output port), and the frames that go in and out of the node. A layout vector `L` holds
   the offsets and shapes; pools and `L` share one memory block `M`, so the kernel is called
   as `kernel(M, k0, n)` whatever the graph;
2. generates the kernel's Python source: a prologue that carves named views out of the pools,
   then a loop over the frame's samples that, at each sample k, copies inputs arriving at their
   ticks, runs every block's output function in sorted order (slower blocks on their ticks:
   Simulink single-tasking multirate), then every update function, then copies outgoing signals
   into their frames;
3. writes the source to the kernel cache under a name derived from its content (which includes
   a hash of every block's source code) and imports it, so numba's own on-disk cache lets an
   unchanged graph start without compiling.

Parameter values live in the pools, not in the code: two subjects' profiles share one kernel.

The package: `layout` (the pools), `plan` (a node's blocks, ports and arrays), `codegen` (the
kernel's source), `cache` (writing, importing and compiling kernels), `kernel_support` (the
intrinsics generated code calls).
"""
from .cache import Kernel, kernel_signature, load_kernel
from .layout import Layout
from .plan import NodePlan, Port, block_arrays, frames_capacity, plan_node

__all__ = ["Kernel", "Layout", "NodePlan", "Port", "block_arrays", "frames_capacity",
           "kernel_signature", "load_kernel", "plan_node"]

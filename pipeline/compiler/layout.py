"""The memory of a node's kernel: every array it needs, in three pools in one block.

Each block's `data()` constants and `state()`, one buffer per signal (the current sample of
every output port) and the frames that go in and out of the node are laid out in three pools
(float64 `F`, int64 `I`, bool `B`). A layout vector `L` holds the offsets and shapes; pools and
`L` share one memory block `M`, so the kernel is called as `kernel(M, k0, n)` whatever the graph.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

POOLS = {"f": np.float64, "i": np.int64, "b": np.bool_}
POOL_NAMES = {"f": "F", "i": "I", "b": "B"}
DTYPE_POOL = {"float64": "f", "int64": "i", "bool": "b"}
#: The pools live in one byte block, passed to the kernel as its only array: numba unboxes
#: each array argument on every call (~30 ns each), a quarter of a frame call's cost.
#: Block layout: a header of 6 int64 (byte offset and length of F, I, B), then L (the entries'
#: offsets and shapes) at byte HEADER_BYTES, then F, I and B, each starting on an ALIGN boundary.
ALIGN = 64
HEADER_BYTES = 64


@dataclass
class Entry:
    """One array (or scalar) in a pool."""

    var: str          # variable name in the kernel
    pool: str         # "f", "i" or "b"
    start: int
    shape: tuple      # () for a scalar
    lidx: int         # index of its first element in L
    literal: tuple = ()   # per dimension: is its size written into the code (structural)?

    @property
    def size(self) -> int:
        return int(np.prod(self.shape)) if self.shape else 1


class Layout:
    """Where every array of a node lives: `add` places a value in its pool (float64, int64 or
    bool) and records its offset and shape in L; `pools` builds the one memory block the kernel
    takes; `prologue_line` writes the kernel line that carves the array out of it again."""

    def __init__(self):
        self.entries: dict[str, Entry] = {}
        self.chunks = {p: [] for p in POOLS}
        self.sizes = {p: 0 for p in POOLS}
        self.L: list[int] = []

    def add(self, var: str, value, literal=()) -> Entry:
        """Place `value` in its pool. `literal` marks dimensions whose size is structural (a
        signal's width): the kernel's code states them, so the compiler can unroll on them."""
        if isinstance(value, np.ndarray) and value.ndim == 0:
            raise TypeError(f"{var}: a 0-d array cannot be state; use a 1-element array")
        arr = np.asarray(value)
        pool = _pool_of(arr, var)
        arr = np.ascontiguousarray(arr, dtype=POOLS[pool])
        scalar = np.ndim(value) == 0 and not isinstance(value, np.ndarray)
        start = self.sizes[pool]
        shape = () if scalar else arr.shape
        entry = Entry(var, pool, start, shape, len(self.L),
                      tuple(literal) + (False,) * (len(shape) - len(literal)))
        self.L.append(start)
        if not scalar:
            self.L.append(start + arr.size)
            self.L.extend(arr.shape if arr.ndim > 1 else ())
        self.chunks[pool].append(arr.ravel())
        self.sizes[pool] += arr.size
        self.entries[var] = entry
        return entry

    def pools(self) -> dict[str, np.ndarray]:
        """The memory block "m" holding everything, and views of its parts: the pools "f",
        "i", "b" (at least one element each) and the offsets "l"."""
        parts = {"l": np.asarray(self.L or [0], dtype=np.int64)}
        for pool, chunks in self.chunks.items():
            data = np.concatenate(chunks) if chunks else np.zeros(0, POOLS[pool])
            parts[pool] = data.astype(POOLS[pool]) if data.size else np.zeros(1, POOLS[pool])
        offsets, end = {}, HEADER_BYTES
        for name in ("l", "f", "i", "b"):
            offsets[name] = end
            end = -(-(end + parts[name].nbytes) // ALIGN) * ALIGN
        raw = np.zeros(end + ALIGN, np.uint8)
        skip = -raw.ctypes.data % ALIGN                    # the block itself starts aligned
        block = raw[skip:skip + end]
        out = {"m": block}
        for name, part in parts.items():
            view = block[offsets[name]:offsets[name] + part.nbytes].view(part.dtype)
            view[:] = part
            out[name] = view
        header = block[:48].view(np.int64)
        for i, name in enumerate(("f", "i", "b")):
            header[2 * i], header[2 * i + 1] = offsets[name], parts[name].size
        return out

    def block_prologue(self) -> list[str]:
        """The kernel's first lines: the pools and L as views of the memory block M."""
        return ["    H = pool_bytes(M, 0, 6, np.int64)",
                f"    L = pool_bytes(M, {HEADER_BYTES}, {max(len(self.L), 1)}, np.int64)",
                "    F = pool_bytes(M, H[0], H[1], np.float64)",
                "    I = pool_bytes(M, H[2], H[3], np.int64)",
                "    B = pool_bytes(M, H[4], H[5], np.bool_)"]

    def view(self, pools: dict, var: str) -> np.ndarray:
        e = self.entries[var]
        flat = pools[e.pool][e.start:e.start + e.size]
        return flat.reshape(e.shape) if e.shape else flat

    def prologue_line(self, e: Entry) -> str:
        P = POOL_NAMES[e.pool]
        dims = [str(size) if e.literal[d] else "-1" for d, size in enumerate(e.shape)]
        shape = "(" + ", ".join(dims) + ("," if len(dims) == 1 else "") + ")"
        return f"    {e.var} = pool_entry({P}, L, {e.lidx}, {shape})"


def _pool_of(arr: np.ndarray, var: str) -> str:
    kind = arr.dtype.kind
    if kind == "f":
        return "f"
    if kind in "iu":
        return "i"
    if kind == "b":
        return "b"
    raise TypeError(f"{var}: arrays of dtype {arr.dtype} cannot go into a kernel "
                    "(use float64, int64 or bool)")


def np_dtype(dtype: str):
    """The numpy dtype of a signal dtype name."""
    return {"float64": np.float64, "int64": np.int64, "bool": np.bool_}[dtype]

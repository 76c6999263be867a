"""Compiled functions: how a block marks the code numba compiles into a node's kernel.

A block's per-sample functions are marked `@compiled` in its class body; the name says the role
(Simulink's):

    @compiled
    def step(gain, u, y):          # outputs and state update in one (feedthrough-only blocks)
    @compiled
    def output(x, y):              # mdlOutputs: y from the state (and feedthrough inputs)
    @compiled
    def update(x, u):              # mdlUpdate: the state from the inputs
    @compiled
    def ahead(ring, pos, y):       # the next frame of outputs from the state (delays)

They take no `self`: their arguments are bound by name to the block's ports, `data()` and
`state()` entries and the engine's `k` and `stop` (see `pipeline.block.contract`); a name that
would bind to two of them is refused when the node is planned. Helpers they call are module
functions marked `@compiled_helper`. Linters are told that `@compiled` functions take no
`self` (pyproject.toml: pep8-naming staticmethod-decorators).

Each is compiled by numba once per signature, as a function of its own marked for LLVM to inline
wherever it is called (`forceinline`): in the kernel it sees the pools' arrays directly (no call,
no reference counting), and literal signal widths let LLVM unroll its loops (it is linked as it
was before numba's O3 passes, so it is optimised there once: `pipeline.block.inlining`). Compiled on its
own, it is typed and lowered once for every graph that uses the block, and numba's on-disk cache
keeps it for the next process (`pipeline.block.function_cache`). Inlining at
numba's level instead (`inline="always"`) typed and lowered it again at every call site, inside
one huge function: the reach-to-grasp kernel's compile grew much faster than its block count.

Only kernels call them, so numba builds them no entry point from Python and none from C (its
CPython and cfunc wrappers were a fifth of their compile: the main job's 36 functions took 12.0 s
against 15.1-15.5 s in one process). A kernel's source takes the dispatcher from
`compiled_function(name).dispatcher`; the class attribute is the `Compiled` itself, and calling
it from Python is a TypeError (a numba function without its wrapper would crash the process).
"""
from __future__ import annotations

import ast
import inspect
import textwrap

from numba import njit
from numba.core.compiler import Compiler

from . import inlining
from .function_cache import use_library_cache

inlining.install()        # the kernels link compiled functions unoptimised: LLVM optimises them in place

#: the names a block's compiled functions may have, and what each is for
FUNCTION_ROLES = {
    "step": "outputs and state update in one sample (every input direct feedthrough)",
    "output": "outputs from the state and the feedthrough inputs (Simulink's mdlOutputs)",
    "update": "the state from the inputs (Simulink's mdlUpdate)",
    "ahead": "the next frame of outputs from the state alone (a delay feeding another node)",
}
#: argument names the engine binds itself: the block's sample index and the node's stop flag
SPECIAL_ARGS = ("k", "stop")
NUMBA_OPTIONS = {"error_model": "numpy", "nogil": True}


class _LinkedOnlyCompiler(Compiler):
    """numba's compiler, the library it fills made for linking only (inlining.py): a block
    function is only ever linked into kernels, so nothing would run its own machine code."""

    def compile_extra(self, func):
        if self.state.library is None:
            self.state.library = inlining.linked_only_library(self.state.targetctx.codegen(),
                                                              func.__qualname__)
        return super().compile_extra(func)


class Compiled:
    """A block function marked `@compiled`: the Python function, its argument names, and the
    numba dispatcher the kernels call."""

    def __init__(self, fn):
        self.python = getattr(fn, "py_func", fn)
        self.args = tuple(inspect.signature(self.python).parameters)
        self.dispatcher = njit(forceinline=True, no_cpython_wrapper=True, no_cfunc_wrapper=True,
                               pipeline_class=_LinkedOnlyCompiler, **NUMBA_OPTIONS)(self.python)
        self.name = self.python.__name__
        self._can_raise: bool | None = None

    def __set_name__(self, owner, name: str) -> None:
        self.name = name

    def __get__(self, instance, owner=None):
        return self

    def __call__(self, *args, **kwargs):
        raise TypeError(f"the block function {self.python.__qualname__} runs in a node's kernel only "
                        "(numba builds it no entry point from Python): run the block in a graph, "
                        "or call its Python function, .python")

    def can_raise(self) -> bool:
        if self._can_raise is None:         # read once: every kernel's source asks, every start
            self._can_raise = function_can_raise(self.python)
        return self._can_raise


def compiled(fn) -> Compiled:
    """Mark a block's per-sample function (step, output, update or ahead) for numba."""
    return Compiled(fn)


def compiled_helper(fn=None, *, inline: bool = True, cache: bool = False):
    """Mark a module function that compiled block functions call (or `data()` calls, from Python).

    inline=True (the default): numba inlines it into its caller, like the block functions: for
    small helpers on the per-sample path. inline=False: compiled once as a function of its own
    (LLVM still inlines it where it pays), for large ones whose inlining would cost compile time.
    cache=True: the block functions' on-disk cache (function_cache.py), for helpers called from
    Python at load time (the kernels get them through the block functions' cache anyway)."""
    def mark(function):
        python = getattr(function, "py_func", function)
        options = dict(NUMBA_OPTIONS)
        if inline:
            options["inline"] = "always"
        dispatcher = njit(**options)(python)
        if cache:
            use_library_cache(dispatcher)
        return dispatcher
    return mark if fn is None else mark(fn)


def function_can_raise(fn) -> bool:
    """Whether a compiled function's code can raise: a `raise` statement in it or in a compiled
    helper it calls (read from their syntax trees). With error_model="numpy" and no bounds
    checks nothing else raises, so the kernel records which block runs only before these."""
    trees = syntax_trees(fn)
    if any(tree is None for tree in trees):
        return True          # no source to read: assume it can
    return any(isinstance(node, ast.Raise) for tree in trees for node in ast.walk(tree))


def code_size(fn) -> int:
    """The syntax-tree nodes of a compiled function and the helpers it calls: how much numba
    has to compile for it, to compile the largest first (pipeline.compiler.parallel)."""
    return sum(sum(1 for _ in ast.walk(tree)) for tree in syntax_trees(fn) if tree is not None)


def syntax_trees(fn) -> list:
    """The syntax trees of a function and of every compiled helper it calls, transitively (None
    for one whose source cannot be read)."""
    trees, seen, pending = [], set(), [fn]
    while pending:
        function = pending.pop()
        if function in seen:
            continue
        seen.add(function)
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(function)))
        except (OSError, TypeError, SyntaxError):
            trees.append(None)
            continue
        trees.append(tree)
        scope = getattr(function, "__globals__", {})
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
                helper = getattr(scope.get(node.func.id), "py_func", None)
                if helper is not None:
                    pending.append(helper)
    return trees

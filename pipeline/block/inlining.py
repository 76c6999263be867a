"""Compiled functions reach the kernels unoptimised, so LLVM optimises them once, in place.

A block function is a numba function of its own, marked `forceinline` (LLVM's `alwaysinline`),
and a kernel links its module and inlines it; so with the helpers it calls. numba links the
module it has already fully optimised (its O3 module passes), which ran on the function alone:
loops over signal widths it did not know yet were vectorised or unrolled for any width, and
after inlining LLVM cannot undo that. The reach-to-grasp kernel ran 10% slower than with the
same functions inlined by numba itself (5.2 against 5.8 M samples/s).

`install()` makes every numba library but a kernel keep a copy of its module as it was before
those passes, and hand that copy to whatever links it (and to numba's on-disk cache, which
stores the module for linking beside the machine code). A kernel is never linked into anything,
so it keeps no copy (its cache entry stays small).

A block function's own machine code is never run: numba builds it no entry point (compiled.py),
and the kernels link its module. So its library is made for linking only (`linked_only_library`):
its module is kept, unoptimised, for linking, and numba's O3 passes and machine code are spent on
its environment's global alone, which numba fills in when it compiles or loads the function.
For the main job's 36 functions, compiled in one process, the finalize of their libraries (O3
and machine code) fell from 4.5 to 2.5 s: what is left is the compiled helpers' and numba's own
subroutines', which Python may call.

This replaces two methods of numba's CPU code library, an internal API:
tests/engine/test_block_cache.py checks the kernels are built this way; if a numba release
renames them, nothing is replaced and the kernels are only slower to compile and run.
"""
from __future__ import annotations

from numba.core import codegen

#: the generated kernels' module names begin with this (pipeline.compiler.cache.load_kernel)
KERNEL_MODULE_PREFIX = "rf_kernel_"

_Library = codegen.CPUCodeLibrary
_numba_optimize_final_module = getattr(_Library, "_optimize_final_module", None)
_numba_get_module_for_linking = getattr(_Library, "_get_module_for_linking", None)


def is_kernel(library) -> bool:
    """Whether the library holds a generated kernel (its functions' mangled names say their module)."""
    external = codegen.ll.Linkage.external
    return any(KERNEL_MODULE_PREFIX in fn.name for fn in library._final_module.functions
               if not fn.is_declaration and fn.linkage == external)


def linked_only_library(codegen_, name: str):
    """A numba library whose functions are only ever linked into others (a block function's)."""
    library = codegen_.create_library(name)
    library.enable_object_caching()          # as numba's lowering does, for its on-disk cache
    library.linked_only = True
    return library


def _optimize_final_module(self):
    if not is_kernel(self):
        self.module_before_o3 = self._final_module.clone()
    if getattr(self, "linked_only", False):
        environments = _environments_only(self._final_module)
        if environments is not None:
            self._final_module = environments
            return
    _numba_optimize_final_module(self)


#: numba's mangled name of a function's environment (funcdesc.env_name: the NumbaEnv namespace)
ENV_PREFIX = "_ZN08NumbaEnv"


def _environments_only(module):
    """The module's environment globals alone: what numba's set_env looks up in the machine code
    (at compile and at cache load), and nothing else to optimise or to generate code for. None
    if it has none by that name (a numba that names them otherwise): set_env would write to
    address 0, so the library is then optimised and generated whole, as numba does."""
    environments = [str(gv) for gv in module.global_variables if gv.name.startswith(ENV_PREFIX)]
    if not environments:
        return None
    lines = [f'target triple = "{module.triple}"', f'target datalayout = "{module.data_layout}"']
    return codegen.ll.parse_assembly("\n".join(lines + environments))


def _get_module_for_linking(self):
    before = getattr(self, "module_before_o3", None)
    if before is None or self._shared_module is not None:
        return _numba_get_module_for_linking(self)
    self._ensure_finalized()
    optimised, self._final_module = self._final_module, before     # numba's own linkage fix-up, on the copy
    try:
        return _numba_get_module_for_linking(self)       # kept as its _shared_module from now on
    finally:
        self._final_module = optimised
        self.module_before_o3 = None


def install() -> None:
    """Replace the two methods of numba's CPU code library (nothing, if it has no such methods)."""
    if _numba_optimize_final_module is None or _numba_get_module_for_linking is None:
        return
    _Library._optimize_final_module = _optimize_final_module
    _Library._get_module_for_linking = _get_module_for_linking

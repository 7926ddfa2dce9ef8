"""The decorator of every kernel (``nopython``, ``nogil``, cached on disk, compiled on
first call: a scene compiles only the kernels it uses), ``kernel`` (the same without
reference counting, for the hot loops), ``unmanaged`` and ``prefetch``.

numba keeps the cache beside the source where that folder is writable, else in
``NUMBA_CACHE_DIR`` or the user's cache folder. Where no folder can be written at all,
numba refuses ``cache=True`` when the function is decorated; then the kernel is
compiled in every process instead (slower to start, the same results).

numba checks a cached function against its own source file only: a kernel whose callee
(in another module) changed would load its old machine code. So the cache of the
project's kernels is keyed by the whole package's sources (``package_stamp``): any
change to them, a new version or an edit, compiles the kernels afresh.
"""
from __future__ import annotations

import ctypes
import os
import threading

from llvmlite import ir
from numba import njit
from numba.core import caching, cgutils, types
from numba.extending import intrinsic

from .ahead import PACKAGE, package_stamp


class _PackageStamp:
    """A numba cache locator for the package's own functions, stamped with
    ``package_stamp`` instead of the function's file alone."""

    def get_source_stamp(self):
        return package_stamp()

    @classmethod
    def from_function(cls, py_func, py_file):
        if not os.path.abspath(py_file).startswith(PACKAGE + os.sep):
            return None
        return super().from_function(py_func, py_file)


def _install_locators() -> None:
    """Ahead of each of numba's locators backed by a source file, the same stamped
    with the package's sources (the others are left as they are: they never see our
    files)."""
    impl = caching.CacheImpl
    if any(issubclass(c, _PackageStamp) for c in impl._locator_classes):
        return
    ours = [type("Package" + c.__name__.lstrip("_"), (_PackageStamp, c), {})
            for c in impl._locator_classes if issubclass(c, caching._SourceFileBackedLocatorMixin)]
    impl._locator_classes = ours + list(impl._locator_classes)


_install_locators()


def jit(fn=None, **options):
    """``numba.njit(nogil=True, cache=True, **options)``, without the cache where none
    can be kept. Use bare (``@jit``) or with options (``@jit(inline="always")``).

    No C wrapper (``no_cfunc_wrapper``: the C-callable entry numba adds so that a
    function can be passed as a first-class function value, which none of ours is, and
    which would only cost compile time)."""
    def wrap(f):
        try:
            return njit(nogil=True, cache=True, no_cfunc_wrapper=True, **options)(f)
        except RuntimeError:  # "cannot cache function ...: no locator available"
            return njit(nogil=True, no_cfunc_wrapper=True, **options)(f)

    return wrap if fn is None else wrap(fn)


def kernel(fn=None, **options):
    """``jit`` compiled without numba's reference counting (``_nrt=False``): no atomic
    count on any array a function binds, passes or receives, so helpers called per lane
    or per packet cost nothing but their work. Only for functions that allocate nothing
    (numba refuses to compile an allocation there); the arrays must be kept alive by the
    caller, as arguments from Python are. (With counting, a packet's helpers would still
    call ``NRT_incref``/``NRT_decref`` on the arrays ``unmanaged`` stripped, each call a
    no-op that costs time.)"""
    return jit(fn, _nrt=False, **options)


def helper(fn=None, **options):
    """``kernel`` for a small function called only from compiled code: inlined by LLVM
    where it is called (``forceinline``: compiled once, no call's cost, no numba copy of
    its code in each caller, which costs seconds of compiling), and without the CPython
    wrapper (the code converting Python's arguments, which only a call from Python
    needs; numba refuses such a call), which would only cost compile time."""
    return kernel(fn, no_cpython_wrapper=True, forceinline=True, **options)


def driver(fn):
    """``kernel`` for a function that links many LLVM-inlined callees (the tile kernel's
    driver): its own code goes straight to the optimisation of the whole linked module
    (``_lean_compiles``), which does all that the function-level passes run first would."""
    _DRIVERS.add(fn)
    return kernel(fn)


#: the Python functions ``driver`` marked; the kind of library each compile in progress makes
_DRIVERS: set = set()
_making = threading.local()
HELPER, DRIVER = "helper", "driver"


def _kind(compiler) -> str | None:
    """HELPER for a function of this package numba compiles without a CPython wrapper
    (only compiled code calls it, and LLVM inlines it there), DRIVER for a ``driver``,
    else None."""
    fn = compiler.py_func
    if not getattr(fn, "__module__", "").startswith(__package__.rsplit(".", 1)[0] + "."):
        return None
    if fn in _DRIVERS:
        return DRIVER
    return HELPER if compiler.targetoptions.get("no_cpython_wrapper") else None


def _lean_compiles() -> bool:
    """Let numba skip, for this package's functions, the compiling work whose result
    is never used (whether installed):

    * a helper's library is only ever linked into its callers, where the optimisation
      of the whole linked module and the machine code are made again: its own module
      gets the function-level passes only, no machine code, and it is cached as LLVM
      bitcode (from which a later caller links it the same way);
    * a driver's own code skips the function-level passes (its linked module is
      optimised whole).

    The code a caller ends with is optimised by the same passes as before, so images
    are the same. Needs numba's code-library internals; where they differ from what is
    expected (another numba), nothing is changed."""
    from numba.core import codegen, dispatcher

    lib, fc = codegen.CPUCodeLibrary, dispatcher._FunctionCompiler
    needed = ("_optimize_functions", "_optimize_final_module", "_finalize_final_module", "_finalize_dynamic_globals",
              "_verify_declare_only_symbols", "serialize_using_object_code", "serialize_using_bitcode")
    if not all(hasattr(lib, n) for n in needed) or not hasattr(fc, "_compile_core") \
            or not hasattr(codegen.JITCPUCodegen, "create_library") or not hasattr(codegen.JITCPUCodegen, "set_env") \
            or not hasattr(codegen.JITCPUCodegen, "unserialize_library"):
        return False
    compile_core, create = fc._compile_core, codegen.JITCPUCodegen.create_library
    unserialize = codegen.JITCPUCodegen.unserialize_library
    optimize_functions, optimize_module = lib._optimize_functions, lib._optimize_final_module
    finalize_module, serialize = lib._finalize_final_module, lib.serialize_using_object_code

    def _compile_core(self, args, return_type):
        stack = _making.__dict__.setdefault("stack", [])
        stack.append(_kind(self))
        try:
            return compile_core(self, args, return_type)
        finally:
            stack.pop()

    def create_library(self, name, **kwargs):
        library = create(self, name, **kwargs)
        stack = getattr(_making, "stack", None)
        library._raycast_kind = stack[-1] if stack else None
        return library

    def _optimize_functions(self, ll_module):
        if getattr(self, "_raycast_kind", None) != DRIVER:
            optimize_functions(self, ll_module)

    def _optimize_final_module(self):
        if getattr(self, "_raycast_kind", None) != HELPER:
            optimize_module(self)

    def _finalize_final_module(self):
        if getattr(self, "_raycast_kind", None) != HELPER:
            return finalize_module(self)
        self._finalize_dynamic_globals()  # what numba does, without handing the module to the JIT
        self._verify_declare_only_symbols()
        self._finalized = True

    def serialize_using_object_code(self):
        if getattr(self, "_raycast_kind", None) == HELPER:
            return self.serialize_using_bitcode()
        return serialize(self)

    def set_env(self, env_name, env):
        address = self._engine.get_global_value_address(env_name)
        if address:  # none for a helper, whose module the JIT never loads
            (ctypes.c_void_p * 1).from_address(address)[0] = ctypes.c_void_p(id(env))

    def unserialize_library(self, serialized):
        stack = _making.__dict__.setdefault("stack", [])
        stack.append(HELPER if serialized[1] == "bitcode" else None)  # only helpers are kept as bitcode
        try:
            return unserialize(self, serialized)
        finally:
            stack.pop()

    fc._compile_core = _compile_core
    codegen.JITCPUCodegen.unserialize_library = unserialize_library
    codegen.JITCPUCodegen.create_library = create_library
    codegen.JITCPUCodegen.set_env = set_env
    lib._optimize_functions, lib._optimize_final_module = _optimize_functions, _optimize_final_module
    lib._finalize_final_module, lib.serialize_using_object_code = _finalize_final_module, serialize_using_object_code
    return True


LEAN = _lean_compiles()


def _strip(context, builder, ty, value):
    if isinstance(ty, types.Array):
        ary = context.make_array(ty)(context, builder, value)
        ary.meminfo = ir.Constant(ary.meminfo.type, None)
        ary.parent = ir.Constant(ary.parent.type, None)
        return ary._getvalue()
    if isinstance(ty, types.BaseTuple):
        items = [_strip(context, builder, t, builder.extract_value(value, i)) for i, t in enumerate(ty)]
        return context.make_tuple(builder, ty, items)
    return value


@intrinsic
def unmanaged(typingctx, x):
    """``x`` (an array, or a tuple holding arrays, at any depth) as views that numba
    does not reference-count.

    numba counts references to every array it passes to a function, with atomic
    instructions; in a kernel that hands a dozen arrays to small helpers per packet,
    those counts took 35 % of a tile's time on one core (measured with perf), and more
    on two, where both threads count on the same arrays. A kernel's entry strips its
    arguments once; the caller keeps the arrays alive for the call (arguments from
    Python are), so only arrays the kernel did not allocate may be stripped."""
    def codegen(context, builder, sig, args):
        return _strip(context, builder, sig.args[0], args[0])

    return x(x), codegen


@intrinsic
def prefetch(typingctx, array, i, j):
    """A hint to load element [i, j] of a 2-D array into the cache (LLVM's prefetch,
    for reading, kept in every level); no effect on any value, and none for an index
    out of bounds (nothing is read). A kernel issues the loads of a packet's lanes
    together, so that their cache misses overlap instead of following one another."""
    def codegen(context, builder, sig, args):
        aty = sig.args[0]
        ary = context.make_array(aty)(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, aty, ary, [args[1], args[2]], wraparound=False,
                                       boundscheck=False)
        i32 = ir.IntType(32)
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.VoidType(), [ptr.type, i32, i32, i32]),
                                            "llvm.prefetch.p0")
        builder.call(fn, [ptr, ir.Constant(i32, 0), ir.Constant(i32, 3), ir.Constant(i32, 1)])
        return context.get_dummy_value()

    return types.none(array, i, j), codegen


#: below this many items a structure's builders run as plain Python (``interpreted``)
SMALL = 64


def interpreted(fn, n: int):
    """``fn`` (a ``jit`` function) itself where ``n`` items are many, its plain Python
    function where they are fewer than ``SMALL``: a builder that a small scene runs once
    takes milliseconds interpreted and seconds to compile (the first run of the
    showcase, 10 shapes, compiled the BVH builder's 3 s for a 10-item tree). The same
    code either way, in float64, so the same structure."""
    return fn.py_func if n < SMALL else fn

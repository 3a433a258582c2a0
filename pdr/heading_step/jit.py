"""How the heading step is compiled: numba's ``njit`` with a cache that knows the whole package.

The one module of pdr that imports numba. numba keys a function's cache on its own file only, and
a compiled function carries the code of every function it calls: a change in ``filter.py`` would
leave ``loop.py``'s cached ``batch_run`` with the old filter. So every function of the step is
cached under a stamp of all the package's files (:data:`PACKAGE_STAMP`, SHA-256 of their text):
change any of them, and every function compiles again (once, then it is cached).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from numba import njit
from numba.core.caching import FunctionCache

_HERE = Path(__file__).resolve().parent
PACKAGE_STAMP = hashlib.sha256(b"".join(p.read_bytes() for p in sorted(_HERE.glob("*.py")))).hexdigest()


class _PackageCache(FunctionCache):
    """numba's function cache, its index key extended by :data:`PACKAGE_STAMP`."""

    def _index_key(self, sig, codegen):  # noqa: ANN001, ANN202
        return (*super()._index_key(sig, codegen), PACKAGE_STAMP)


def _compiled(signature: str | None = None, nogil: bool = True, **options):  # noqa: ANN003, ANN202
    """``njit`` cached under the package stamp; where numba finds no writable cache folder, compiled per process.

    numba writes its cache beside the package's files (``pdr/heading_step/__pycache__``), or where
    that folder is read-only (a system site-packages) in its user cache folder
    (``$NUMBA_CACHE_DIR``, else ``~/.cache/numba``); with neither writable it refuses
    ``cache=True`` at decoration, and then the step is compiled in every process rather than not at all.
    A ``signature`` is compiled (or loaded) at once and is then the only one.
    """

    def deco(f):  # noqa: ANN001, ANN202
        try:
            d = njit(cache=True, nogil=nogil, **options)(f)
        except RuntimeError:  # "cannot cache function ...: no locator available"
            d = njit(cache=False, nogil=nogil, **options)(f)
        else:
            if hasattr(d, "enable_caching"):  # not under NUMBA_DISABLE_JIT=1 (a plain function then)
                d._cache = _PackageCache(f)  # the dispatcher's cache (what enable_caching sets), keyed on the package
        if signature is not None and hasattr(d, "disable_compile"):
            d.compile(signature)
            d.disable_compile()
        return d

    return deco


# The per-event functions allocate nothing and run without numba's reference counting (_nrt=False):
# with it every call between compiled functions counts the references of each array it passes
# (atomic operations, ~50–100 ns a call here, most of an event's cost). The few that allocate
# (the entry points) keep it.
# No inline="always" (numba deep-copies an inlined body into its caller and types it again there,
# where the caller's many branches make typing slower than linear), but forceinline: LLVM's
# alwaysinline on the compiled function, so that one call of an entry point is one function with
# no calls inside (LLVM does not inline a callee this big by itself: each call passed every array
# as its 7–9 fields on the stack, ~20 % of the batch loop), at no cost in typing.
pyjit = _compiled(_nrt=False, forceinline=True)  # called from Python too
# a call of ~1 µs keeps the GIL: releasing and taking it again costs more than the call's own work
pycall = _compiled(nogil=False, _nrt=False, forceinline=True)
inner = _compiled(_nrt=False, forceinline=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)  # from compiled code only
alloc = _compiled()  # allocates arrays: reference counting on
batch = _compiled(_nrt=False)  # a loop over a recording: allocates nothing, no reference counting (atomics per event)


@_compiled("void(float64[::1], int64, int64, float64)", _nrt=False, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def fill(a, start, stop, value):
    """``a[start:stop] = value``, as a loop (a slice assignment costs numba seconds to compile).

    One signature, compiled at import: calls with constant bounds use it rather than compiling one
    more copy per constant.
    """
    for i in range(start, stop):
        a[i] = value

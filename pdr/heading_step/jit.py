"""How the heading step is compiled: numba's ``njit`` with a cache that knows the whole package.

The one module of pdr that imports numba. numba keys a function's cache on its own file only, and
a compiled function carries the code of every function it calls: a change in ``filter.py`` would
leave ``loop.py``'s cached ``batch_run`` with the old filter. So every function of the step is
cached under a stamp of all the package's files (:data:`PACKAGE_STAMP`, SHA-256 of their text):
change any of them, and every function compiles again (once, then it is cached).

The cache is kept by that stamp, not by where the files are: in the user's cache folder
(:data:`CACHE_ROOT`), one folder per stamp and numba and numpy version (:data:`STAMP_DIR`), so every
copy of the same files (a checkout and the wheel installed from it, two virtual environments)
compiles once between them. When a new folder is made, those of other stamps (older versions,
past edits) unused for :data:`STALE_AFTER_DAYS`, and all but the :data:`KEEP_OTHER_STAMPS` newest,
are removed. Where that folder cannot be written (or the files are in a zip), numba's own places.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import tempfile
import time
from pathlib import Path

import numba
import numpy as np
from numba import njit
from numba.core import config, event
from numba.core.caching import CompileResultCacheImpl, FunctionCache
from numba.misc.appdirs import AppDirs

from pdr import notices


def package_stamp(folder: Path) -> str:
    """SHA-256 of the text of every ``*.py`` file in ``folder`` (a copy of this package, in name order)."""
    return hashlib.sha256(b"".join(p.read_bytes() for p in sorted(Path(folder).glob("*.py")))).hexdigest()


_HERE = Path(__file__).resolve().parent
PACKAGE_STAMP = package_stamp(_HERE)
#: the step's source files are there to stamp (not in a zip, a frozen bundle, a .pyc-only install:
#: there numba's own places, stamped by the zip or the executable, keep the cache)
_STAMPED = any(_HERE.glob("*.py"))


def _cache_root() -> Path | None:
    """``$NUMBA_CACHE_DIR/pdr`` when set, else the user's cache folder (``$XDG_CACHE_HOME/pdr``, ``~/.cache/pdr``).

    A relative (or empty) ``XDG_CACHE_HOME`` is ignored, as the XDG specification says: the cache
    never lands in whatever folder the process was started in.
    """
    if config.CACHE_DIR:
        return Path(config.CACHE_DIR) / "pdr"
    root = Path(AppDirs(appname="pdr", appauthor=False).user_cache_dir)
    if root.is_absolute():
        return root
    try:
        return Path.home() / ".cache" / "pdr"
    except RuntimeError:  # no HOME and no passwd entry: no user cache folder (numba's own places then)
        return None


#: the parent of the stamps' folders (None: no user cache folder to be found)
CACHE_ROOT = _cache_root()
STAMP_PREFIX = "heading-step-"
#: this package's folder in it, one per numba and numpy version too (numba keeps one version's entries in an
#: index, and its code branches on numpy's: two environments with the same files would otherwise clash)
STAMP_DIR = (CACHE_ROOT / f"{STAMP_PREFIX}{PACKAGE_STAMP[:20]}-numba-{numba.__version__}-numpy-{np.__version__}"
             if CACHE_ROOT is not None else None)
STALE_AFTER_DAYS = 30.0
#: the most folders of other stamps kept however recent (each edit of the step makes one, ~7 MB)
KEEP_OTHER_STAMPS = 4


class _CompileNotice(event.Listener):
    """At the start of pdr's first compile in this process, the hooks of :data:`pdr.notices.first_compile` (once)."""

    said = False

    def on_start(self, ev) -> None:  # noqa: ANN001
        if self.said:
            return
        mod = getattr(getattr(ev.data.get("dispatcher"), "py_func", None), "__module__", None) or ""
        if not (mod == "pdr" or mod.startswith("pdr.")):
            return  # another package's compile (or a function made by exec, of no module)
        self.said = True
        for hook in notices.first_compile:
            try:
                hook()
            except Exception:  # noqa: BLE001, S110 - a hook's fault must not fail the compile it announces
                pass

    def on_end(self, ev) -> None:  # noqa: ANN001
        pass


#: the listener of this process (numba calls it at every compile)
COMPILE_LISTENER = _CompileNotice()
event.register("numba:compile", COMPILE_LISTENER)


@functools.lru_cache(maxsize=1)
def _stamp_dir_ready() -> bool:
    """Make :data:`STAMP_DIR` (removing stale folders of other stamps) or mark it used; False if not writable."""
    if STAMP_DIR is None or not _STAMPED:
        return False
    try:
        new = not STAMP_DIR.is_dir()
        STAMP_DIR.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=STAMP_DIR).close()
        os.utime(STAMP_DIR)  # used now: not stale for another STALE_AFTER_DAYS
    except OSError:
        return False
    if new:
        _prune_other_stamps()
    return True


def _prune_other_stamps() -> None:
    """Remove other stamps' folders unused for :data:`STALE_AFTER_DAYS`, and all but the :data:`KEEP_OTHER_STAMPS` newest."""
    others = []
    for d in CACHE_ROOT.glob(f"{STAMP_PREFIX}*"):
        try:
            if d != STAMP_DIR and d.is_dir():
                others.append((d.stat().st_mtime, d))
        except OSError:
            continue
    others.sort(reverse=True)
    limit = time.time() - STALE_AFTER_DAYS * 86400.0
    for i, (mtime, d) in enumerate(others):
        if mtime < limit or i >= KEEP_OTHER_STAMPS:
            shutil.rmtree(d, ignore_errors=True)


class _StampLocator:
    """numba's cache locator (its duck type) for :data:`STAMP_DIR`: the source's stamp is the package's."""

    def __init__(self, py_func, py_file: str) -> None:  # noqa: ANN001
        self._lineno = py_func.__code__.co_firstlineno
        self._py_file = py_file  # numba names it when a function cannot be cached

    @classmethod
    def from_function(cls, py_func, py_file):  # noqa: ANN001, ANN206
        return cls(py_func, py_file) if _stamp_dir_ready() else None

    def ensure_cache_path(self) -> None:
        STAMP_DIR.mkdir(parents=True, exist_ok=True)

    def get_cache_path(self) -> str:
        return str(STAMP_DIR)

    def get_source_stamp(self) -> str:
        return PACKAGE_STAMP

    def get_disambiguator(self) -> str:
        return str(self._lineno)


class _StampedImpl(CompileResultCacheImpl):
    """numba's cache of compile results, found in :data:`STAMP_DIR` first (numba's own places where it is not writable)."""

    _locator_classes = [_StampLocator, *CompileResultCacheImpl._locator_classes]


class _PackageCache(FunctionCache):
    """numba's function cache in :data:`STAMP_DIR`, its index key extended by :data:`PACKAGE_STAMP` (wherever it is kept)."""

    _impl_class = _StampedImpl

    def _index_key(self, sig, codegen):  # noqa: ANN001, ANN202
        return (*super()._index_key(sig, codegen), PACKAGE_STAMP)

    def save_overload(self, sig, data) -> None:  # noqa: ANN001
        """Save as numba does; a cache that cannot be written costs a compile next time, not the call.

        (A full disk, a folder removed meanwhile: numba lets the OSError through on Linux.)
        """
        try:
            super().save_overload(sig, data)
        except OSError:
            pass


def _compiled(signature: str | None = None, nogil: bool = True, **options):  # noqa: ANN003, ANN202
    """``njit`` cached under the package stamp; where no cache folder is writable, compiled per process.

    The cache is :data:`STAMP_DIR`; where it cannot be written, numba's own places:
    ``$NUMBA_CACHE_DIR`` when set, else beside the package's files (``pdr/heading_step/__pycache__``),
    else its user cache folder. With none
    writable the step is compiled in every process rather than not at all.
    A ``signature`` is compiled (or loaded) at once and is then the only one.
    """

    def deco(f):  # noqa: ANN001, ANN202
        d = njit(cache=False, nogil=nogil, **options)(f)
        if hasattr(d, "enable_caching"):  # not under NUMBA_DISABLE_JIT=1 (a plain function then)
            try:
                d._cache = _PackageCache(f)  # the dispatcher's cache (what enable_caching sets)
            except RuntimeError:  # "cannot cache function ...: no locator available"
                pass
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

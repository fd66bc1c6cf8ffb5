"""How the model's kernels are compiled: numba in nopython mode, cached on disk, threads settable.

Every physics function of the model is one ``@kernel`` (``numba.njit``) function: it runs
compiled, and runs as plain Python under ``NUMBA_DISABLE_JIT=1`` (slow, but steppable in a
debugger). There is no second numpy copy of any equation.

Compiled code is cached (``cache=True``) in a per-user folder named by a hash of every source
file of this package's model (but the few that no kernel depends on, ``UNCOMPILED_MODULES``),
and each cached kernel is stamped with that hash, so an edit to any kernel, or to a callee in
another file, starts a fresh cache instead of serving stale machine code (numba alone only
checks the file of the function it loads). Where the package
is installed does not matter: the same sources share one cache (an editable install, a colcon
install tree, a CI clone). The folder is ``$ROCKER_BOGIE_CACHE_DIR`` if set, else
``$XDG_CACHE_HOME/rocker_bogie_sim/numba`` (default ``~/.cache/...``): writable also when
the package itself is installed read-only (a colcon install, a system site-packages).
``rocker_bogie compile`` (``make compiled``) prunes the folders of other sources unused for two
weeks (``prune_old_caches``; the three most recent are always kept); importing prunes nothing.

Threads: batched calls run their rovers in parallel on ``threads()`` threads:
``$ROCKER_BOGIE_THREADS`` (default: all cores numba sees), or a ``Simulator``'s ``threads``;
a node and a look-ahead on one machine should each take part of the cores, not all of them.
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
import shutil
import time
from pathlib import Path

import numba
import numpy as np
from numba.core import caching

__all__ = [
    "kernel",
    "inline_kernel",
    "parallel_kernel",
    "prange",
    "cache_dir",
    "cache_root",
    "cache_is_warm",
    "prune_old_caches",
    "source_hash",
    "threads",
    "clamp_threads",
    "jit_enabled",
    "kernel_array",
    "timed_first_call",
]

_MODEL_DIR = Path(__file__).resolve().parent
log = logging.getLogger("rocker_bogie_sim.model")


#: Model modules no compiled code depends on: they define no kernel and no other model module
#: imports them (test_kernel_equivalence checks both), so an edit to them keeps the cache.
UNCOMPILED_MODULES = (
    "autonomy.py",
    "decisions.py",
    "lookahead.py",
    "mission.py",
    "planner.py",
    "promises.py",
    "recovery.py",
)


@functools.lru_cache(maxsize=1)
def source_hash() -> str:
    """First 16 hex digits of the SHA-256 of every ``.py`` file of the model (names and bytes)
    but ``UNCOMPILED_MODULES``, the numba version and the settings that change the compiled
    code (bounds checks, optimisation level): a debugging run with ``NUMBA_BOUNDSCHECK=1``
    never loads unchecked code. All those files, not only those with kernels: the records'
    layouts and the constants the kernels read live beside them."""
    h = hashlib.sha256()
    for path in sorted(p for p in _MODEL_DIR.glob("*.py") if p.name not in UNCOMPILED_MODULES):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    h.update(numba.__version__.encode())
    h.update(f"boundscheck={numba.config.BOUNDSCHECK} opt={numba.config.OPT}".encode())
    return h.hexdigest()[:16]


def cache_root() -> Path:
    """The folder holding one cache folder per version of the model's sources."""
    root = os.environ.get("ROCKER_BOGIE_CACHE_DIR")
    if not root:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        root = os.path.join(base, "rocker_bogie_sim", "numba")
    return Path(root)


def cache_dir() -> Path:
    """The folder compiled kernels of these sources are cached in (see the module doc)."""
    return cache_root() / source_hash()


def cache_is_warm() -> bool:
    """True if compiled kernels of these sources are on disk (a start then loads, not compiles)."""
    path = cache_dir()
    return path.is_dir() and any(path.glob("step.step_serial-*.nbi"))


#: The sensors' kernels (``rocker_bogie_sim.sensors``) call the model's: they are cached in a
#: subfolder of the model's cache named by a hash of their own sources, so an edit to either
#: starts them afresh, and an edit to a sensor leaves the model's kernels cached.
_SENSORS_DIR = _MODEL_DIR.parent / "sensors"


@functools.lru_cache(maxsize=1)
def sensors_hash() -> str:
    """First 16 hex digits of the SHA-256 of the sensors' ``.py`` files (names and bytes)."""
    h = hashlib.sha256()
    for path in sorted(_SENSORS_DIR.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


class _ModelCacheLocator(caching._CacheLocator):
    """numba cache locator for the model's kernels: one folder per version of the sources
    (``cache_dir``), stamped with their hash, wherever the package is installed; the sensors'
    kernels in a subfolder of it (``_SENSORS_DIR``)."""

    def __init__(self, py_func, py_file, sensors=False):
        self._lineno = py_func.__code__.co_firstlineno
        self._sensors = sensors

    def get_cache_path(self):
        return str(cache_dir() / f"sensors-{sensors_hash()}") if self._sensors else str(cache_dir())

    def get_source_stamp(self):
        return source_hash() + (sensors_hash() if self._sensors else "")

    def get_disambiguator(self):
        return str(self._lineno)

    @classmethod
    def from_function(cls, py_func, py_file):
        try:
            folder = Path(py_file).resolve().parent
            if folder not in (_MODEL_DIR, _SENSORS_DIR):
                return None
            self = cls(py_func, py_file, sensors=folder == _SENSORS_DIR)
            self.ensure_cache_path()
        except OSError:  # no writable cache folder: numba's own locators are tried next
            return None
        return self


def prune_old_caches(keep: int = 3, max_age_days: float = 14.0) -> list[Path]:
    """Remove the cache folders of other model sources not used for ``max_age_days``, always
    keeping the ``keep`` most recently used (several checkouts of different versions, e.g.
    git worktrees, then keep their caches instead of recompiling in turn); returns the folders
    removed. Called by ``rocker_bogie compile``."""
    try:
        current = cache_dir().resolve()
        others = sorted(
            (p for p in cache_root().iterdir() if p.is_dir() and p.resolve() != current),
            key=lambda p: p.stat().st_mtime,
            reverse=True,
        )
        cutoff = time.time() - max_age_days * 86400.0
        stale = [p for p in others[keep:] if p.stat().st_mtime < cutoff]
    except OSError:
        return []
    for old in stale:
        shutil.rmtree(old, ignore_errors=True)
    return stale


def _register_cache_locator() -> None:
    """Put ``_ModelCacheLocator`` first in numba's list and mark this version's folder used.
    At import, before the first ``@kernel``: numba picks a function's locator when it is
    decorated. (numba has no public hook for a cache stamped by other files' sources, hence
    the subclass of its private locator.)"""
    if _ModelCacheLocator not in caching.CacheImpl._locator_classes:
        caching.CacheImpl._locator_classes.insert(0, _ModelCacheLocator)
    try:
        cache_dir().mkdir(parents=True, exist_ok=True)
        os.utime(cache_dir())
    except OSError:
        pass


_register_cache_locator()

#: numba's prange (plain range when the JIT is disabled).
prange = numba.prange


def jit_enabled() -> bool:
    """False under ``NUMBA_DISABLE_JIT=1``: every kernel is then plain Python."""
    return not numba.config.DISABLE_JIT


def kernel_array(a):
    """A plain array of one of the model's record dtypes (e.g. ``np.zeros(B, ROVER_T)``) as the
    kernels take it: itself when compiled; under ``NUMBA_DISABLE_JIT=1`` a view of the same memory
    with ``numpy.record`` elements, because the uncompiled kernels read fields as attributes.

    Compiled calls want the module's own dtype object: numba looks a structured array's type up
    in a table keyed by its dtype, and compares an equal dtype that is another object field by
    field on every call. A recarray view makes a new dtype object per array; passed to the
    kernels it cost each ``Simulator`` after a process's first about 25 us per call."""
    return a if jit_enabled() else a.view(np.recarray).view(np.ndarray)


def kernel(fn):
    """Compile ``fn`` in nopython mode, cached; numpy's error model (a division by zero gives
    inf or NaN, as the equations' numpy form did, and costs no check)."""
    return numba.njit(cache=True, nogil=True, error_model="numpy")(fn)


def inline_kernel(fn):
    """As ``kernel``, inlined into every kernel that calls it (numba's ``inline="always"``):
    for the few-line lookups called per rim point, where a call costs more than the body."""
    return numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")(fn)


def parallel_kernel(fn):
    """As ``kernel``, with ``prange`` loops run on the thread pool (``threads()``)."""
    return numba.njit(cache=True, nogil=True, error_model="numpy", parallel=True)(fn)


def threads() -> int:
    """Threads a batched call runs on by default: ``$ROCKER_BOGIE_THREADS`` if set, else every
    core numba sees (at most ``NUMBA_NUM_THREADS``)."""
    if not jit_enabled():
        return 1
    env = os.environ.get("ROCKER_BOGIE_THREADS", "").strip()
    if env:
        try:
            return max(1, min(int(env), numba.config.NUMBA_NUM_THREADS))
        except ValueError:
            log.warning(f"ROCKER_BOGIE_THREADS = {env!r} is not a whole number; using every core")
    return numba.config.NUMBA_NUM_THREADS


def clamp_threads(n: int) -> int:
    """``n`` threads, cut to the cores numba sees (``NUMBA_NUM_THREADS``) with a warning: numba
    refuses more."""
    if not jit_enabled():
        return 1
    top = numba.config.NUMBA_NUM_THREADS
    if n > top:
        log.warning(f"{n} threads asked for, {top} available: using {top}")
    return max(1, min(int(n), top))


def timed_first_call(what: str, call, logger=None) -> float:
    """Run ``call()`` once and log how long it took to load (from the cache) or compile ``what``;
    returns the seconds. Nothing sits silently while numba compiles. ``logger``: anything with
    ``info`` and ``warning`` taking one string (a ``logging.Logger``, an rclpy logger)."""
    logger = logger or log
    warm = cache_is_warm()
    if jit_enabled():
        if warm:
            logger.info(f"loading the compiled {what} from {cache_dir()}")
        else:
            logger.warning(
                f"compiling the {what} (the first run after an install or an edit of the model; one to "
                f"three minutes on two cores, cached in {cache_dir()} afterwards)"
            )
    t0 = time.perf_counter()
    call()
    dt = time.perf_counter() - t0
    if jit_enabled():
        logger.info(f"{what} {'loaded' if warm else 'compiled'} in {dt:.1f} s")
    return dt

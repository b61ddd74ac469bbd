"""numba's on-disk cache for the compiled MTG kernels, keyed on everything they compile.

numba keys a cached function on its own source file only: the kernels of
:mod:`lbmsk.muscle.compiled` and :mod:`lbmsk.muscle.mtg_kernels` inline the equations of
:mod:`lbmsk.muscle.equations` and freeze its layout constants (``TAU0``, ``N_PER_MTG``, ...), so an
edit of equations.py -- or an upgrade that changes it but not the kernels' files -- left the old
equations running from the cache (measured: numba and numpy evaluators 15.75 N·m apart after one
edited constant). Here every kernel is cached under one directory per :func:`cache_key`: a SHA-256
of the sources of the equations and of both kernel modules (and of this one), the packed
parameters' layout and the numba version. Another key is another directory, so a stale kernel is
never found, and nothing needs deleting by hand.

The directory is the first usable of ``$NUMBA_CACHE_DIR/lbmsk-<key>``, the package's own
``lbmsk/muscle/__pycache__/numba-<key>`` and numba's user-wide cache folder (``~/.cache/numba``)
``/lbmsk-<key>``. None of them writable -- a read-only install with an unwritable home, where numba
itself raised "cannot cache function" -- compiles in memory for the process instead (each
process then compiles again: seconds, not an error).
"""

from __future__ import annotations

import functools
import hashlib
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

# The files whose source the kernels compile (the equations inlined, the loops, this locator).
KEYED_SOURCES = ("equations.py", "compiled.py", "mtg_kernels.py", "kernel_cache.py")
KEY_LENGTH = 16  # hex digits of the SHA-256 in the directory name


def _layout() -> tuple[tuple[str, int], ...]:
    """The packed parameters' layout the kernels freeze: the named rows and their counts."""
    # deferred for start-up: lbmsk.muscle.equations 88 ms, lbmsk.muscle.parameters 20 ms
    from lbmsk.muscle import equations as E
    from lbmsk.muscle.parameters import N_JOINTS

    names = ("TAU0", "ANGLE_P1", "ANGLE_P2", "ANGLE_P3", "VELOCITY_X_SCALE", "VELOCITY_GAMMA", "VELOCITY_Z_SCALE",
             "VELOCITY_R", "N_PER_MTG", "PASSIVE_LOW_GAIN", "PASSIVE_LOW_OFFSET", "PASSIVE_HIGH_GAIN",
             "PASSIVE_HIGH_OFFSET", "PASSIVE_DAMPING", "N_PER_JOINT")
    return (*((name, int(getattr(E, name))) for name in names), ("N_JOINTS", int(N_JOINTS)))


@functools.cache
def cache_key() -> str | None:
    """SHA-256 (hex, :data:`KEY_LENGTH` digits) of :data:`KEYED_SOURCES`, the layout and numba's
    version; None when a source cannot be read (then nothing is cached)."""
    import numba

    digest = hashlib.sha256(f"numba {numba.__version__}; layout {_layout()!r}".encode())
    folder = Path(__file__).parent
    for name in KEYED_SOURCES:
        try:
            source = (folder / name).read_bytes()
        except OSError:
            return None
        digest.update(name.encode() + b"\0" + hashlib.sha256(source).digest())
    return digest.hexdigest()[:KEY_LENGTH]


def _usable(path: Path) -> bool:
    # numba's own test of a cache folder: create it, then write a file in it
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    return True


def candidate_directories(key: str) -> list[Path]:
    """Where the kernels of ``key`` may be cached, in order of preference."""
    import numba
    from numba.misc.appdirs import AppDirs

    out = []
    user_folder = getattr(numba.config, "CACHE_DIR", "")  # NUMBA_CACHE_DIR
    if user_folder:
        out.append(Path(user_folder) / f"lbmsk-{key}")
    out.append(Path(__file__).parent / "__pycache__" / f"numba-{key}")
    out.append(Path(AppDirs(appname="numba", appauthor=False).user_cache_dir) / f"lbmsk-{key}")
    return out


@functools.cache
def cache_directory() -> Path | None:
    """The directory of this process's kernels (:func:`candidate_directories`' first usable), or
    None: compile in memory."""
    key = cache_key()
    if key is None:
        return None
    return next((path for path in candidate_directories(key) if _usable(path)), None)


@functools.cache
def _cache_class(directory: str, key: str):
    """numba's FunctionCache with one locator: ``directory``, stamped with ``key``."""
    from numba.core.caching import CompileResultCacheImpl, FunctionCache, _CacheLocator

    class KeyedLocator(_CacheLocator):
        def __init__(self, py_func, py_file):
            self._lineno = py_func.__code__.co_firstlineno

        def get_cache_path(self):
            return directory

        def get_source_stamp(self):
            return key  # the key covers every source compiled, not only the function's own file

        def get_disambiguator(self):
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func, py_file):
            return cls(py_func, py_file)

    class KeyedImpl(CompileResultCacheImpl):
        _locator_classes = [KeyedLocator]

    class KeyedCache(FunctionCache):
        _impl_class = KeyedImpl

    return KeyedCache


def njit(function: Callable[..., Any], **options: Any) -> Any:
    """``numba.njit(**options)(function)``, cached on disk under :func:`cache_directory` (in
    memory only when there is none)."""
    import numba

    dispatcher = numba.njit(**options)(function)
    directory = cache_directory()
    if directory is not None:
        # what Dispatcher.enable_caching() does, with the keyed locator instead of numba's own
        dispatcher._cache = _cache_class(str(directory), cache_key())(function)
    return dispatcher

"""The disk cache of dpct's numba kernels, which a bad cache cannot break (docs/design.md §15).

Every compiled kernel is declared with :func:`kernel`, numba's ``njit`` with its cache,
in the same files as numba's own ``cache=True`` (``NUMBA_CACHE_DIR``, else ``__pycache__``
beside the source, else the user's cache folder), with three differences:

- an entry that does not load (a truncated or corrupt ``.nbi`` index or ``.nbc`` data file)
  is a miss: the kernel compiles and the entry is written afresh;
- a folder that can be read but not written, which holds fresh entries for a kernel, is
  used to load them, ahead of the next writable folder (numba skips a folder it cannot write);
- when no folder is usable, or an entry cannot be written, the kernels compile without the
  cache and one warning says so, naming the folder and ``NUMBA_CACHE_DIR``.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable
from typing import Any, ClassVar

import numba
from numba.core import caching

#: Set once a cache warning has been given: one line per process is enough.
_warned: list[str] = []


def _warn(what: str, where: str, fix: str) -> None:
    """Warn, once per process, that kernels compile without the cache: what, where, fix."""
    if not _warned:
        _warned.append(where)
        warnings.warn(f"dpct.kernel_cache: {what} ({where}); {fix}", stacklevel=2)


def _numba_locator(*names: str) -> Any:
    """One of numba's cache locators; 0.68 dropped the leading underscore of their names."""
    for name in names:
        if hasattr(caching, name):
            return getattr(caching, name)
    return None


def _read_only(locator: Any) -> Any:
    """A variant of a numba locator that accepts its folder when it can read it."""

    class ReadOnly(locator):
        def ensure_cache_path(self) -> None:
            if not os.access(self.get_cache_path(), os.R_OK | os.X_OK):
                raise OSError(f"{self.get_cache_path()} cannot be read")

    ReadOnly.__name__ = ReadOnly.__qualname__ = "ReadOnly" + locator.__name__.lstrip("_")
    return ReadOnly


_USER = _numba_locator("UserProvidedCacheLocator", "_UserProvidedCacheLocator")
_IN_TREE = _numba_locator("InTreeCacheLocator", "_InTreeCacheLocator")
_USER_WIDE = _numba_locator("UserWideCacheLocator", "_UserWideCacheLocator")
_READ_ONLY = tuple(_read_only(locator) for locator in (_USER, _IN_TREE, _USER_WIDE) if locator)


class _AnyImpl(caching.CompileResultCacheImpl):
    """numba's compile-result cache, with each writable folder followed by its read-only one."""

    _locator_classes: ClassVar[list] = [
        locator
        for writable in caching.CompileResultCacheImpl._locator_classes
        for locator in (writable, *(r for r in _READ_ONLY if r.__bases__[0] is writable))
    ]


class _IndexDataFile(caching.IndexDataCacheFile):
    """numba's index and data files, where a file that does not load is a miss."""

    def _load_index(self) -> dict:
        try:
            return super()._load_index()
        except Exception:  # truncated, corrupt or unreadable: the index is empty
            return {}

    def _load_data(self, name: str) -> Any:
        try:
            return super()._load_data(name)
        except Exception:  # truncated, corrupt or unreadable: no entry
            return None


class KernelCache(caching.FunctionCache):
    """The disk cache of one kernel: numba's, robust to bad entries and read-only folders.

    Attributes:
        read_only: the folder is used to load entries only.
    """

    _impl_class: Any = _AnyImpl

    def __init__(self, py_func: Callable) -> None:
        self._open(py_func)
        if self.read_only and not self._cache_file._load_index():
            # No fresh entry for this kernel there: numba's writable folders, if any.
            self._impl_class = caching.CompileResultCacheImpl
            self._open(py_func)

    def _open(self, py_func: Callable) -> None:
        super().__init__(py_func)
        self._kernel = py_func.__qualname__
        self.read_only = isinstance(self._impl.locator, _READ_ONLY)
        self._cache_file = _IndexDataFile(
            cache_path=self._cache_path,
            filename_base=self._impl.filename_base,
            source_stamp=self._impl.locator.get_source_stamp(),
        )

    def load_overload(self, sig: Any, target_context: Any) -> Any:
        """The cached kernel for a signature, or None: an entry that does not load is a miss."""
        try:
            return super().load_overload(sig, target_context)
        except Exception:
            return None

    def save_overload(self, sig: Any, data: Any) -> None:
        """Write a kernel just compiled; if that cannot be done, warn once and go on."""
        if self.read_only:
            _warn(
                f"the read-only numba cache has no fresh entry for {self._kernel}, "
                "so it compiles on every run",
                self._cache_path,
                "set NUMBA_CACHE_DIR to a writable folder, or rebuild that cache",
            )
            return
        try:
            super().save_overload(sig, data)
        except Exception as e:
            reason = e.strerror if isinstance(e, OSError) and e.strerror else repr(e)
            _warn(
                f"the numba cache cannot be written ({reason}), "
                "so the kernels compile on every run",
                self._cache_path,
                "make that folder writable or delete it, or set NUMBA_CACHE_DIR to a writable one",
            )


class _NoFolder(caching.NullCache):
    """No folder can hold the cache: the kernel compiles on every run, with one warning."""

    def __init__(self, py_func: Callable) -> None:
        source = os.path.dirname(py_func.__code__.co_filename)
        self._folder = numba.config.CACHE_DIR or os.path.join(source, "__pycache__")

    def save_overload(self, sig: Any, data: Any) -> None:
        """Warn once, after the first compile, rather than for kernels never called."""
        _warn(
            "no folder can hold the numba cache, so the kernels compile on every run",
            self._folder,
            "set NUMBA_CACHE_DIR to a writable folder",
        )


def kernel(function: Callable | None = None, **options: Any) -> Any:
    """A kernel: numba's ``njit(cache=True, **options)``, cached by :class:`KernelCache`.

    Used bare (``@kernel``) or with numba's options (``@kernel(inline="always")``). When no
    folder can hold the cache, the kernel compiles without it, with one warning when it does.
    """
    if function is None:
        return lambda f: kernel(f, **options)
    dispatcher = numba.njit(**options)(function)
    if not hasattr(dispatcher, "_cache"):  # NUMBA_DISABLE_JIT: the Python function itself
        return dispatcher
    try:
        dispatcher._cache = KernelCache(function)
    except Exception:  # numba: "cannot cache function ...: no locator available ..."
        dispatcher._cache = _NoFolder(function)
    return dispatcher

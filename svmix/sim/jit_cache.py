"""numba's on-disk cache, kept honest across files.

numba keys a cached function on its own source file only. A compiled step that calls rules
from other files (formulas.py, the junction model) compiles them into itself, so editing
those files would leave the cached step running the old dynamics. These helpers add the
other files' stamps to the cache key."""

from __future__ import annotations

import os
from types import ModuleType

from numba.core.registry import CPUDispatcher


def _label(path: str) -> str:
    """'figure_eight/kernel_jit.py': the file and its folder (two families may both have a
    kernel_jit.py)."""
    return os.path.join(os.path.basename(os.path.dirname(path)), os.path.basename(path))


def cache_depends_on(dispatcher, *modules: ModuleType) -> None:
    """Make numba's on-disk cache of `dispatcher` also go stale when `modules` change.
    Call before the first call. (numba's private cache attributes; if they change, the
    cache keeps numba's own key, as before.)"""
    stamps = tuple((_label(m.__file__), os.stat(m.__file__).st_mtime,
                    os.stat(m.__file__).st_size) for m in modules)
    cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    if cache_file is not None and hasattr(cache_file, "_source_stamp"):
        cache_file._source_stamp = (cache_file._source_stamp, stamps)


def module_cache_depends_on(namespace: dict, *modules: ModuleType) -> None:
    """cache_depends_on for every compiled function defined in the module whose globals()
    are `namespace` (call it at the end of that module)."""
    for obj in list(namespace.values()):
        if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == namespace["__name__"]:
            cache_depends_on(obj, *modules)

"""BLAS thread control for tight loops of small dense factorisations."""

from __future__ import annotations

import contextlib
from functools import lru_cache


@lru_cache(maxsize=1)
def _openblas_handles() -> list:
    """(get, set) thread-count functions of every OpenBLAS numpy and scipy loaded."""
    import ctypes

    handles = []
    try:
        with open("/proc/self/maps") as maps:
            paths = {line.split()[-1] for line in maps if "openblas" in line and line.rstrip().endswith(".so")}
    except OSError:
        return handles
    for path in sorted(paths):
        try:
            library = ctypes.CDLL(path)
        except OSError:
            continue
        for suffix in ("64_", ""):
            getter = getattr(library, f"scipy_openblas_get_num_threads{suffix}", None)
            setter = getattr(library, f"scipy_openblas_set_num_threads{suffix}", None)
            if getter is not None and setter is not None:
                handles.append((getter, setter))
                break
    return handles


@contextlib.contextmanager
def single_threaded_blas():
    """Run the block with one BLAS thread.

    The fits factor tall, thin Jacobians (thousands x ten) hundreds of times: on a
    small shared machine, OpenBLAS's thread pool makes each SVD ten times slower
    than one thread does. The previous thread counts are restored afterwards.
    """
    handles = _openblas_handles()
    previous = []
    for getter, setter in handles:
        previous.append(getter())
        setter(1)
    try:
        yield
    finally:
        for (getter, setter), count in zip(handles, previous):
            setter(count)

"""BLAS threads: the library owns them, so results and speed do not depend on the environment.

The package's dense matrices are small (tens to a few hundred rows). There, BLAS threads
cost more than they gain (measured: ``robstab`` of the paper study's H-infinity controller
took 4.2 s with one OpenBLAS thread and 45 s with two on a loaded 2-core machine), and a
different thread count changes the rounding of some kernels, so a margin moved in its 13th
digit with ``OPENBLAS_NUM_THREADS``. Every heavy entry point therefore runs inside
:func:`blas_threads`, which sets the BLAS libraries loaded in the process (OpenBLAS, MKL,
BLIS, through ``threadpoolctl``) to a fixed thread count for the duration of the call and
restores the caller's setting afterwards. The count does not depend on the core count or on
the machine's load; parallelism comes from processes (the study's mu pool, Dask sweeps).

The one knob: the environment variable ``SMARTBEAM_BLAS_THREADS`` (read at every outermost
call): a positive integer, or ``off`` to leave the BLAS setting alone. Default ``1``.

Thread safety: the BLAS setting is process-wide. Calls from several threads share one
setting through a reference count: the first call to enter sets it, the last to leave
restores it. While any smartbeam call runs, other numpy work in the same process also uses
the library's thread count.
"""

from __future__ import annotations

import functools
import os
import sys
import threading
import types

from .errors import ConfigError

__all__ = ["blas_threads", "with_blas_threads", "configured_threads", "ENV_VAR"]

#: environment variable that overrides the library's BLAS thread count
ENV_VAR = "SMARTBEAM_BLAS_THREADS"
DEFAULT_THREADS = 1

_lock = threading.Lock()
_depth = 0
_restore = None          # the active threadpoolctl limit (restored by the last to leave)
_controller = None       # cached threadpoolctl.ThreadpoolController
_modules_seen = -1       # len(sys.modules) when it was made


def configured_threads() -> int | None:
    """BLAS threads the library uses (``None``: leave the BLAS setting alone)."""
    raw = os.environ.get(ENV_VAR, "").strip()
    if not raw:
        return DEFAULT_THREADS
    if raw.lower() in ("off", "none", "default"):
        return None
    try:
        n = int(raw)
    except ValueError:
        n = 0
    if n < 1:
        raise ConfigError(ENV_VAR, raw, "must be a positive integer or 'off'")
    return n


def _limit(n: int):
    """Set the loaded BLAS libraries to ``n`` threads; return the object that restores.

    The scan of loaded libraries (~0.5 ms) is cached and redone when a module was imported
    since (an import, e.g. of slycot, can load another BLAS).
    """
    global _controller, _modules_seen
    from threadpoolctl import ThreadpoolController

    if _controller is None or len(sys.modules) != _modules_seen:
        _controller = ThreadpoolController()
        _modules_seen = len(sys.modules)
    _release_control()
    return _controller.limit(limits=n, user_api="blas")


def _release_control() -> None:
    """Let the calling thread set OpenBLAS's process-wide limit.

    threadpoolctl >= 3.6 lets only one "controlling" thread change a pthreads OpenBLAS and
    silently ignores the others; the reference count under ``_lock`` already serializes the
    changes, so the thread that enters first or leaves last takes control.
    """
    try:
        from threadpoolctl import OpenBLASController
    except ImportError:  # pragma: no cover - older threadpoolctl: every thread may set
        return
    clear = getattr(OpenBLASController, "clear_controlling_thread", None)
    if clear is not None:
        clear(force=True)


class blas_threads:
    """Context manager: the library's BLAS thread count inside, the caller's outside.

    Re-entrant and safe to use from several threads at once.

    Examples
    --------
    >>> import numpy as np
    >>> from smartbeam._threads import blas_threads
    >>> with blas_threads():
    ...     x = np.linalg.solve(np.eye(3), np.ones(3))
    >>> x.tolist()
    [1.0, 1.0, 1.0]
    """

    def __enter__(self):
        global _depth, _restore
        with _lock:
            if _depth == 0:
                n = configured_threads()
                _restore = None if n is None else _limit(n)
            _depth += 1
        return self

    def __exit__(self, *exc):
        global _depth, _restore
        with _lock:
            _depth -= 1
            if _depth == 0 and _restore is not None:
                _release_control()
                _restore.restore_original_limits()
                _release_control()
                _restore = None
        return False


def with_blas_threads(func):
    """Decorator: run ``func`` inside :class:`blas_threads`.

    The wrapper is created with ``func``'s module globals, so that doctest (which only
    collects functions whose globals are their module's) still finds ``func``'s examples.
    """
    ctx = blas_threads

    def wrapper(*args, **kwargs):
        with ctx():
            return func(*args, **kwargs)

    w = types.FunctionType(wrapper.__code__, func.__globals__, func.__name__, None,
                           wrapper.__closure__)
    return functools.update_wrapper(w, func)

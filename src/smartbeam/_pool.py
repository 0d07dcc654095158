"""The start method of the study's mu-analysis pool (standard library only).

``forkserver`` where the platform has it: one server process imports the analysis modules
once and every worker forks from it, which costs about 0.5 s of CPU less for a pool of two
than each worker importing numpy, scipy and smartbeam. Elsewhere (Windows) ``spawn``.
Neither forks the calling process, so both are safe next to threads. As with ``spawn``, each
worker runs the caller's ``__main__`` module as ``__mp_main__`` (the ``smartbeam`` script
imports only the light command-line parser; a user's script needs the usual
``if __name__ == "__main__":`` guard).

:func:`start_pool_server` starts the server ahead of the pool, so that its imports overlap
the caller's (the ``smartbeam run`` command calls it before importing anything numerical).
If a forkserver is already running (started by the application), it is used as it is and the
workers import the analysis modules on their first task.
"""

from __future__ import annotations

import multiprocessing as mp

from ._cores import one_blas_thread, usable_cores

__all__ = ["pool_context", "start_pool_server"]

#: the analysis modules the mu tasks import (inside the tasks: the caller hands the tasks out
#: before it imports them; the workers have them preloaded)
ANALYSIS_MODULES = ("smartbeam.robust.margins", "smartbeam.robust.performance",
                    "smartbeam.robust.sampling", "smartbeam.design.wcgain")
#: what the forkserver imports before it forks the workers: the pool's worker loop, the task
#: module, those, and the optimizers the analyses import on first use (SLSQP for lower
#: bounds, brentq for crossings)
WORKER_MODULES = ("concurrent.futures.process", "smartbeam.study.mu_tasks", *ANALYSIS_MODULES,
                  "scipy.optimize")


def pool_context():
    """The multiprocessing context of the mu pool (see the module notes)."""
    if "forkserver" in mp.get_all_start_methods():
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(list(WORKER_MODULES))
        return ctx
    return mp.get_context("spawn")


def start_pool_server() -> None:
    """Start the forkserver now, with one BLAS thread (a no-op without forkserver or with a
    single usable core, where the study runs its analyses in-process)."""
    if usable_cores() < 2 or "forkserver" not in mp.get_all_start_methods():
        return
    from multiprocessing import forkserver

    pool_context()
    with one_blas_thread():
        forkserver.ensure_running()

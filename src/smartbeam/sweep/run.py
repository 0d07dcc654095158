"""Run a sweep on Dask (or any ``concurrent.futures.Executor``): ``run_sweep``.

Every point is one task (:func:`smartbeam.sweep.points.execute_point`); the client records
each finished point at once (:class:`smartbeam.sweep.store.PointStore`), so an interrupted
sweep resumes where it stopped. A worker that dies has its running points rescheduled by the
Dask scheduler (``distributed.scheduler.allowed-failures`` times); a point whose task kills
every worker it lands on is recorded as failed with Dask's ``KilledWorker`` message. Each
future is recorded once, so no point is recorded twice.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import time
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

from .._cores import ONE_THREAD_ENV, usable_cores
from ..errors import ConfigError, ConvergenceError, SmartBeamError
from .points import execute_point
from .spec import SweepSpec, load_sweep, sweep_from_dict
from .store import PointStore

if TYPE_CHECKING:  # pragma: no cover
    import xarray

__all__ = ["run_sweep", "default_workers", "ONE_THREAD_ENV"]

_POLL_S = 0.1
_NO_WORKER_TIMEOUT_S = 120.0


def default_workers() -> int:
    """Number of cores this process may use (the LocalCluster's worker count)."""
    return usable_cores()


@contextlib.contextmanager
def _local_cluster(workers: int, allowed_failures: int):
    import dask
    from dask.distributed import Client, LocalCluster

    with dask.config.set({"distributed.scheduler.allowed-failures": allowed_failures}):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               host="127.0.0.1", scheduler_port=0, dashboard_address=None,
                               silence_logs=logging.ERROR, env=dict(ONE_THREAD_ENV))
    try:
        with Client(cluster) as client:
            yield client
    finally:
        cluster.close(timeout=30)


@contextlib.contextmanager
def _backend(client, workers, allowed_failures):
    if client is not None:
        yield client
    elif workers == 0:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(max_workers=1, thread_name_prefix="smartbeam-point") as ex:
            yield ex
    else:
        with _local_cluster(workers or default_workers(), allowed_failures) as c:
            yield c


def _is_dask(client) -> bool:
    return type(client).__module__.startswith("distributed")


class _Loop:
    """Submit the points, record them as they finish, show progress."""

    def __init__(self, client, spec, store, function, progress):
        self.client, self.spec, self.store, self.function = client, spec, store, function
        self.dask = _is_dask(client)
        self.progress = progress
        self.pending: dict = {}
        self.lost: list[str] = []
        self.t0 = time.monotonic()
        self._running, self._checked, self._seen = 0, 0.0, self.t0

    def submit(self, todo):
        nonce = f"{os.getpid()}-{time.time_ns()}"
        for i in todo:
            payload = {"index": i, "key": self.spec.point_key(i),
                       "study": self.spec.study_dict(i)}
            if self.dask:
                f = self.client.submit(execute_point, payload, self.function, pure=False,
                                       key=f"smartbeam-point-{self.spec.hash}-{i}-{nonce}")
            else:
                f = self.client.submit(execute_point, payload, self.function)
            self.pending[f] = i

    def _outcome(self, f, i):
        try:
            return f.result()
        except (KeyboardInterrupt, SystemExit):
            raise
        except BaseException as e:  # the task never raises: this is the infrastructure
            if type(e).__name__ == "KilledWorker":
                return {"index": i, "key": self.spec.point_key(i), "status": "failed",
                        "error": f"KilledWorker: the workers running this point died "
                                 f"repeatedly ({e})", "metrics": {}, "wall_time_s": None}
            self.lost.append(f"point {i}: {type(e).__name__}: {e}")
            return None

    def collect(self) -> int:
        done = [f for f in self.pending if f.done()]
        for f in done:
            i = self.pending.pop(f)
            rec = self._outcome(f, i)
            if rec is not None:
                self.store.record(rec)
        return len(done)

    def running(self) -> int:
        now = time.monotonic()
        if now - self._checked < 1.0:
            return min(self._running, len(self.pending))   # none left: none running
        self._checked = now
        if self.dask:
            mine = {f.key for f in self.pending}
            proc, threads = self.client.processing(), self.client.nthreads()
            self._running = sum(min(sum(k in mine for k in keys), threads.get(w, 1))
                                for w, keys in proc.items())
            if threads:
                self._seen = now
            elif now - self._seen > _NO_WORKER_TIMEOUT_S:
                raise ConvergenceError(f"no Dask worker connected to the scheduler for "
                                       f"{_NO_WORKER_TIMEOUT_S:.0f} s; start workers with "
                                       f"`dask worker {self.client.scheduler.address}` and "
                                       "re-run (finished points are kept)")
        else:
            self._running = sum(f.running() for f in self.pending)
        return self._running

    def cancel(self):
        if self.dask and self.pending:
            self.client.cancel(list(self.pending))
        else:
            for f in list(self.pending):
                f.cancel()

    def wait(self, timeout_s):
        while self.pending:
            if self.collect() == 0:
                time.sleep(_POLL_S)
            self.progress.update(self.store.records, self.running())
            if timeout_s is not None and time.monotonic() - self.t0 > timeout_s:
                self.cancel()
                raise ConvergenceError(f"sweep stopped after timeout_s = {timeout_s} s with "
                                       f"{len(self.pending)} points unfinished; re-run to "
                                       "resume (finished points are kept)")


class _Progress:
    """Points done, failed, running, elapsed and rate on stderr (tqdm), or a callback."""

    def __init__(self, how, total, initial):
        self.how, self.total, self.t0, self.initial = how, total, time.monotonic(), initial
        self.bar = None
        if how is True:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total, initial=initial, file=sys.stderr, unit="pt",
                            desc="sweep", mininterval=0.5, dynamic_ncols=True,
                            bar_format="{desc}: {n}/{total} done{postfix} "
                                       "[{elapsed}, {rate_fmt}]")

    def update(self, records, running):
        done = len(records)
        failed = sum(r["status"] != "ok" for r in records.values())
        if self.bar is not None:
            self.bar.set_postfix_str(f"{failed} failed, {running} running", refresh=False)
            self.bar.update(done - self.bar.n)
        elif callable(self.how):
            self.how({"done": done, "failed": failed, "running": running,
                      "total": self.total, "elapsed_s": time.monotonic() - self.t0})

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _check_threads(client):
    if not _is_dask(client):
        return
    try:
        env = client.run(os.environ.get, "OMP_NUM_THREADS")
    except Exception:  # a check only; never stop a sweep for it
        return
    many = [w for w, v in env.items() if v != "1"]
    if many:
        warnings.warn(f"{len(many)} Dask workers do not set OMP_NUM_THREADS=1: BLAS threads "
                      "will compete with the points for the cores (export OMP_NUM_THREADS=1 "
                      "OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 before `dask worker`)",
                      stacklevel=3)


def _as_spec(sweep_spec) -> SweepSpec:
    if isinstance(sweep_spec, SweepSpec):
        return sweep_spec
    if isinstance(sweep_spec, dict):
        return sweep_from_dict(sweep_spec)
    if isinstance(sweep_spec, str | Path):
        return load_sweep(sweep_spec)
    raise ConfigError("sweep_spec", type(sweep_spec).__name__,
                      "must be a SweepSpec, a sweep file path or parsed TOML tables")


def run_sweep(sweep_spec, client=None, *, out=None, workers=None, restart=False,
              retry_failed=False, progress=True, timeout_s=None,
              point_function=None, allowed_failures=3) -> xarray.Dataset:
    """Run every point of a sweep and return the results as an ``xarray.Dataset``.

    Parameters
    ----------
    sweep_spec : SweepSpec, path or dict
        From :func:`~smartbeam.sweep.spec.load_sweep`, a sweep TOML file, or parsed tables.
    client : dask.distributed.Client or concurrent.futures.Executor, optional
        Where the points run. Default: a ``LocalCluster`` on this machine (``workers``
        processes of one thread, BLAS limited to one thread each), closed at the end.
    out : path, optional
        Output directory: one file per finished point, then ``results.nc`` and
        ``results.csv``. Re-running with the same ``out`` skips the finished points; a changed
        sweep is refused unless ``restart``. None keeps the results in memory only.
    workers : int, optional
        Size of the default LocalCluster (default: the cores this process may use);
        0 runs the points one after the other in this process (no Dask).
    restart : bool
        Discard the results found in ``out`` and start over.
    retry_failed : bool
        Also run again the points recorded as failed.
    progress : bool or callable
        True: a progress bar on stderr (points done, failed, running, elapsed, rate);
        a callable gets ``{"done", "failed", "running", "total", "elapsed_s"}``.
    timeout_s : float, optional
        Wall-time bound of the sweep; when hit, unfinished points are cancelled (they stay
        "missing" and run on the next call) and :class:`~smartbeam.errors.ConvergenceError`
        is raised after the results are written.
    point_function : callable, optional
        ``f(study_tables) -> summary dict`` run for each point instead of the full study
        (:func:`smartbeam.sweep.points.study_summary`); must be importable or picklable by
        the workers.
    allowed_failures : int
        Worker deaths a point may survive on the default LocalCluster.

    Returns
    -------
    xarray.Dataset
        Axes as coordinates, one variable per headline number (``summary.json`` keys with
        dots as underscores), plus ``status``, ``error`` and ``wall_time_s``
        (:mod:`smartbeam.sweep.table`).

    Examples
    --------
    >>> from concurrent.futures import ThreadPoolExecutor
    >>> spec = {"sweep": {"axes": {"uncertainty.stiffness": [0.1, 0.2]}}}
    >>> fake = lambda s: {"hinf": {"gamma": 1 + s["uncertainty"]["stiffness"]}}
    >>> with ThreadPoolExecutor(2) as ex:
    ...     ds = run_sweep(spec, ex, point_function=fake, progress=False)
    >>> ds["hinf_gamma"].values.tolist(), ds.attrs["n_ok"]
    ([1.1, 1.2], 2)
    """
    spec = _as_spec(sweep_spec)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 0):
        raise ConfigError("workers", workers, "must be an integer >= 0 (0: serial)")
    store = PointStore(spec, out, restart=restart)
    todo = store.todo(retry_failed)
    if todo:
        bar = _Progress(progress, spec.n_points, spec.n_points - len(todo))
        try:
            with _backend(client, workers, allowed_failures) as backend:
                _check_threads(backend)
                loop = _Loop(backend, spec, store, point_function, bar)
                try:
                    loop.submit(todo)
                    loop.wait(timeout_s)
                finally:
                    loop.cancel()
                    bar.update(store.records, 0)
        except BaseException:
            with contextlib.suppress(Exception):
                store.write_outputs()
            raise
        finally:
            bar.close()
        if loop.lost:
            store.write_outputs()
            raise SmartBeamError(f"{len(loop.lost)} points could not be run (not recorded; "
                                 f"re-run to retry): {loop.lost[0]}")
    return store.write_outputs()

"""The study's mu-analysis phase: robust stability (with its Monte Carlo cross-check) and robust
performance of every model-based controller, in worker processes when the machine has cores
to spare.

The analyses of the paper study (robust stability and performance of H2, H-infinity and Ks)
are independent and each runs single-threaded numerics, so they run in a process pool
(``forkserver`` where the platform has one, else ``spawn``: :mod:`smartbeam._pool`).
Results do not depend on the number of workers: every iteration in :mod:`smartbeam.robust` is
bounded by counts, not clocks. Inside a daemonic
process (e.g. a Dask worker running a sweep point) the pool is not available and the tasks run
in order in the calling process.
"""

from __future__ import annotations

import multiprocessing as mp
import sys
import threading
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from .._cores import one_blas_thread, usable_cores
from .._pool import pool_context
from .mu_tasks import contradicts
from .mu_tasks import controller_parts as _arrays
from .mu_tasks import shippable_weight as _shippable_weight
from .mu_tasks import task as _task
from .mu_tasks import warm_up as _warm_up

__all__ = ["mu_analyses", "default_workers", "MuPhase"]


def default_workers(n_tasks: int) -> int:
    """Worker processes for ``n_tasks`` analyses: 1 in a daemonic process or a Dask worker
    (a sweep already uses the cores: one point per worker thread), else up to the usable
    cores."""
    if n_tasks <= 1 or mp.current_process().daemon or _in_dask_worker():
        return 1
    return max(1, min(n_tasks, usable_cores()))


def _in_dask_worker() -> bool:
    """Whether this runs in a Dask worker (also one without a nanny, which is not daemonic)."""
    if "distributed" not in sys.modules:
        return False
    try:
        sys.modules["distributed"].get_worker()
    except (ValueError, AttributeError):
        return False
    return True


class MuPhase:
    """The mu phase as a pipeline: worker processes start (and import) at once (with a
    forkserver in a background thread, as starting them waits for the server's imports),
    the analyses are submitted when the controllers exist, the caller does other work
    meanwhile and collects the results at the end. When it does, the analyses no worker has
    started yet are taken from the back of the queue, one at a time, by a spare worker (with
    a forkserver: forked with the analysis modules already imported, where the caller would
    first import them) or else by the caller itself (its core would otherwise idle while the
    workers finish).

    Analyses go to the pool one at a time, when a worker is free (a
    ``ProcessPoolExecutor`` queues one more call than it has workers, and a queued call can
    neither be cancelled nor taken back): workers take the queue from the front, the spare
    worker (or the caller) from the back. :meth:`submit` may be called once per controller,
    as each is designed: the workers then start on the first controller while the caller
    designs the next. The queue stays in kind order (every robust-stability analysis before
    every robust-performance one, as one submission of all the controllers would order
    them).

    With ``workers == 1`` (or inside a daemonic process / Dask worker) nothing runs in the
    background: :meth:`results` computes the analyses in order. The numbers are the same
    either way (every iteration is bounded by counts, and the BLAS thread count is the
    library's, :mod:`smartbeam._threads`).
    """

    def __init__(self, workers: int):
        self.workers = max(1, int(workers))
        self._ex = None
        self._tasks: list = []
        self._run = None
        self._futs: dict = {}
        self._queue: list = []          # analyses not yet given to a worker (nor taken back)
        # the queue is shared with the pool's result thread (re-entrant: a done callback may
        # run at once, inside _fill)
        self._lock = threading.RLock()
        self._submit_one = None
        self._stolen: dict = {}
        self._warned = False            # that the pool broke (warned once)
        self._done_at: dict = {}
        self._t_submit = None
        self._starter = None
        self._names: list = []
        self._controllers: dict = {}
        self._running = 0               # analyses given to the pool and not finished
        self._ready = False             # the workers have started: analyses may go to them
        self._spare = False             # a worker that stands in for the caller (forkserver)
        self._spare_on = False          # ... once the caller waits for the results
        self._spare_busy = False
        self._refused = False           # the pool refused an analysis (e.g. broken)
        self._arrays: dict = {}         # controller arrays shipped to the workers
        self._from_back: list = []      # analyses taken from the back of the queue
        self._cond = threading.Condition(self._lock)
        self._context = None            # (up, weight, analysis) of the first submission
        self.worst_case: dict = {}
        self.per_parameter: dict = {}
        if self.workers > 1:
            ctx = pool_context()
            forked = ctx.get_start_method() == "forkserver"
            # with a forkserver one more worker, forked with the analysis modules imported,
            # takes the caller's place once the caller has done its own work (the caller
            # would otherwise import them: 0.3 s of CPU); spawned workers import anyway
            self._spare = forked
            with one_blas_thread():
                self._ex = ProcessPoolExecutor(self.workers + int(forked), mp_context=ctx)
                if forked:
                    from multiprocessing import forkserver

                    forkserver.ensure_running()    # the server, and so its forks: one thread
                else:
                    self._warm_all()               # spawned children copy the environment
            if forked:
                # starting the workers waits for the forkserver's imports (0.2-0.5 s): in a
                # thread, while this one builds the model and designs the controllers
                self._starter = threading.Thread(target=self._start_workers, daemon=True,
                                                 name="smartbeam-mu-pool-start")
                self._starter.start()
            else:
                self._ready = True

    def _warm_all(self) -> None:
        """Start (and import) every worker now; a pool that fails to start is left for
        :meth:`_fill` to find refusing (the analyses then run in this process)."""
        try:
            for _ in range(self.workers + int(self._spare)):
                self._ex.submit(_warm_up)
        except RuntimeError:          # BrokenProcessPool, or shut down
            pass

    def _start_workers(self) -> None:
        """The background start: the workers, then the analyses queued meanwhile."""
        self._warm_all()
        with self._lock:
            self._ready = True
            self._fill()

    def _started(self) -> None:
        """Wait for the background start of the workers (if any)."""
        if self._starter is not None:
            self._starter.join()
            self._starter = None

    def submit(self, up, controllers: dict, weight, analysis, worst_case: bool = False
               ) -> None:
        """Start robust stability (with sampling) and robust performance of each controller;
        with ``worst_case`` also its worst-case gain (:func:`~smartbeam.wcgain`, in
        :attr:`worst_case` after :meth:`results`).

        May be called again with more controllers (the same ``up``, ``weight`` and
        ``analysis``): their analyses join the queue in kind order."""
        if self._context is None:
            self._start(up, weight, analysis)
        elif self._context[0] is not up or self._context[2] is not analysis:
            raise ValueError("MuPhase.submit: every submission must use the same uncertain "
                             "plant and analysis settings")
        names = [n for n in controllers if n not in self._controllers]
        self._controllers.update({n: controllers[n] for n in names})
        self._names += names
        new = [("rs", n) for n in names] + [("rp", n) for n in names]
        new += [("wc", n) for n in names] if worst_case else []
        paths = tuple(getattr(getattr(up, "physical", None), "paths", ()))
        if len(paths) > 1:           # "which parameter matters": each alone, then all
            new += [(("rs1", p), n) for n in names for p in paths]
        self._tasks = sorted(self._tasks + new, key=_rank)     # stable: kind, then order
        if self._ex is None:
            return
        self._arrays.update({n: _arrays(controllers[n]) for n in names})
        with self._lock:
            self._queue = sorted(self._queue + new, key=_rank)
            self._fill()                # (before the workers have started: their start does)

    def _start(self, up, weight, analysis) -> None:
        """The first submission: what every analysis shares, and how it runs."""
        self._context = (up, weight, analysis)
        self._t_submit = time.perf_counter()
        if self._ex is None:
            self._run = lambda t: _task(t[0], up, self._controllers[t[1]], weight, analysis)
            return
        # control.StateSpace does not pickle, and a worker must not import python-control
        # (nor matplotlib with it): ship arrays and the uncertain plant's recipe
        parts = up.recipe_parts()
        weight = _shippable_weight(weight)
        # what a worker computes, for the analyses this process takes back (_steal)
        self._run = lambda t: _task(t[0], parts, self._arrays[t[1]], weight, analysis)
        self._submit_one = lambda t: self._ex.submit(_task, t[0], parts, self._arrays[t[1]],
                                                     weight, analysis)

    def _done(self, t, spare: bool) -> None:
        """A pool analysis finished: its worker takes the next one."""
        with self._lock:
            self._done_at[t] = time.perf_counter()
            if spare:
                self._spare_busy = False
            else:
                self._running -= 1
            self._fill()

    def _fill(self) -> None:
        """(Lock held.) Give queued analyses to free workers: the front of the queue to the
        ``workers`` regular ones, the back to the spare once it is on (as the caller took
        them before: the kinds at the back are the shorter ones). A refused submission (a
        broken pool, or any error) leaves the analysis queued for the caller
        (:meth:`_value`)."""
        while self._ready and self._queue and not self._refused:
            if self._running < self.workers:
                spare, t = False, self._queue[0]
            elif self._spare_on and not self._spare_busy:
                spare, t = True, self._queue[-1]
            else:
                break
            try:
                f = self._submit_one(t)
            except Exception:            # noqa: BLE001 - BrokenProcessPool, shut down, or any
                # other refusal (this may run in the pool's result thread, where an error
                # would be swallowed and the queue stall): the caller runs the rest itself
                self._refused = True
                break
            self._queue.remove(t)
            self._futs[t] = f
            if spare:
                self._spare_busy = True
                self._from_back.append(t)
            else:
                self._running += 1
            f.add_done_callback(lambda _f, t=t, sp=spare: self._done(t, sp))
        self._cond.notify_all()

    def results(self, errors: dict, clock=None):
        """``(stability, samples, performance)`` dicts keyed by controller name (values are
        results or :class:`~smartbeam.errors.Failure` values; failures are also recorded in
        ``errors``).

        ``clock`` (optional) gets ``start("robustness")`` and ``start("performance")``; in
        the background case it only measures the wait, and :attr:`timings` holds the wall
        time from submission to the last result of each kind.
        """
        out = {}
        if self._ex is not None:
            if clock is not None:
                clock.start("robustness")
            if self._spare:
                with self._lock:
                    self._spare_on = True
                    self._fill()
            else:
                self._steal()
        for kind, phase in (("rs", "robustness"), ("rp", "performance")):
            if clock is not None:
                clock.start(phase)
            for t in self._tasks:
                if t[0] == kind or (kind == "rs" and isinstance(t[0], tuple)):
                    out[t] = self._value(t)
        for t in self._tasks:
            if t[0] == "wc":
                self.worst_case[t[1]] = self._value(t)
        for t, v in out.items():
            if isinstance(t[0], tuple):
                self.per_parameter.setdefault(t[1], {})[t[0][1]] = v
        return self._by_controller(out, errors)

    def _by_controller(self, out: dict, errors: dict):
        """``(stability, samples, performance)`` by controller from the analyses' values
        ``out``, the failures recorded in ``errors``."""
        rs, samples, perf = {}, {}, {}
        for name in self._names:
            rs[name], samples[name], err = out["rs", name]
            if err is not None:
                errors[f"robust_stability.{name}"] = err
            perf[name], err = out["rp", name]
            if contradicts(rs[name], perf[name]):
                # the performance sweep missed the destabilizing set that the stability
                # analysis found (rare: a weak performance weight): again, with it
                perf[name], err = self._run((("rp", rs[name]), name))
            if err is not None:
                errors[f"robust_performance.{name}"] = err
        return rs, samples, perf

    def _steal(self) -> None:
        """Run here the analyses no worker has started yet, the last queued first, until none
        is left: this process's core would otherwise idle while the workers finish. The task
        is the same call a worker makes (same arrays), so the numbers are the same wherever it
        runs."""
        while True:
            with self._lock:
                if not self._queue:
                    return
                t = self._queue.pop()
                self._from_back.append(t)
            self._run_here(t)

    def _run_here(self, t):
        """Run analysis ``t`` in this process (the same call a worker makes)."""
        v = self._stolen[t] = self._run(t)
        self._done_at[t] = time.perf_counter()
        return v

    def _value(self, t):
        if self._ex is None:
            return self._run(t)
        here = False
        with self._lock:
            # queued analyses go to the workers as they free up; one the pool refused runs
            # here (outside the lock: the pool's callbacks need it meanwhile)
            while t not in self._futs and t not in self._stolen:
                if self._refused or not self._ready_or_starting():
                    self._queue.remove(t)
                    here = True
                    break
                self._cond.wait(timeout=1.0)
        if here:
            return self._run_here(t)
        if t in self._stolen:
            return self._stolen[t]
        try:
            return self._futs[t].result()
        except BrokenProcessPool:
            # a worker died (e.g. it re-ran a calling script that lacks the
            # ``if __name__ == "__main__":`` guard): the same call, here
            self._broken()
            return self._run_here(t)

    def _ready_or_starting(self) -> bool:
        """(Lock held.) Whether the workers have started or are starting."""
        return self._ready or (self._starter is not None and self._starter.is_alive())

    def _broken(self) -> None:
        if not self._warned:
            self._warned = True
            warnings.warn(f"the mu worker processes stopped ({self._why_broken()}); the "
                          "analyses run in this process instead, with the same numbers",
                          stacklevel=4)

    def _why_broken(self) -> str:
        """Why the pool broke, from its workers' exit codes: a signal from outside (e.g. the
        whole command being stopped), or a worker that exited (most often a script without
        the ``__main__`` guard, which each worker re-imports)."""
        procs = list((getattr(self._ex, "_processes", None) or {}).values())
        for p in procs:
            p.join(timeout=1.0)           # a broken pool's workers are exiting: their codes
        codes = [p.exitcode for p in procs if p.exitcode is not None]
        signals = sorted({-c for c in codes if c < 0})
        if signals and not any(c >= 0 for c in codes):    # none stopped by itself
            return "a worker was killed by signal " + ", ".join(map(str, signals))
        return ("a script that starts a study must guard its top level with `if __name__ == "
                "'__main__':`, since each worker re-imports it")

    @property
    def timings(self) -> dict:
        """Wall time (s) from submission to the last robust-stability / robust-performance
        result, for analyses that ran in the background (empty otherwise)."""
        if self._ex is None or not self._done_at:
            return {}
        out = {}
        for kind, phase in (("rs", "robustness"), ("rp", "performance")):
            ends = [v for t, v in self._done_at.items()
                    if t[0] == kind or (kind == "rs" and isinstance(t[0], tuple))]
            if ends:
                out[phase] = max(ends) - self._t_submit
        return out

    def close(self) -> None:
        self._started()
        if self._ex is not None:
            self._ex.shutdown(wait=True, cancel_futures=True)
            self._ex = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


_RANKS = {"rs": 0, "rp": 1, "wc": 2}


def _rank(task) -> int:
    """Queue order of an analysis by kind: robust stability, robust performance, worst-case
    gain, then each physical parameter alone."""
    return _RANKS[task[0]] if isinstance(task[0], str) else 3


def mu_analyses(up, controllers: dict, weight, analysis, errors: dict, *, workers=None,
                clock=None):
    """Robust stability, sampling and robust performance of each controller.

    ``controllers`` maps names to controllers; returns ``(stability, samples, performance)``
    dicts keyed by name (values are results or :class:`~smartbeam.errors.Failure` values;
    failures are also recorded in ``errors``). ``clock`` (optional) gets ``start("robustness")`` and
    ``start("performance")``. See :class:`MuPhase` for the pipelined form the study uses.
    """
    n_workers = (default_workers(2 * len(controllers)) if workers is None
                 else max(1, int(workers)))
    with MuPhase(n_workers) as phase:
        phase.submit(up, controllers, weight, analysis)
        return phase.results(errors, clock=clock)

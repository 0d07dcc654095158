"""Write every output of a study into a folder: report, figures, summary and exports.

Used by ``smartbeam run`` inside :func:`smartbeam._outdir.atomic_outdir`; it writes into
whatever folder it is given, so a caller that wants atomicity passes the temporary one.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import signal
import threading
import time
from pathlib import Path

from .._cores import usable_cores
from ..errors import ConfigError
from ..io.atomic import atomic_write
from ..io.tables import study_to_dict
from ..io.toml import dumps
from .export import write_json, write_mat, write_netcdf
from .html import figure_png, render_html
from .study_figures import study_figures

__all__ = ["write_outputs", "FORMATS", "DEFAULT_FORMATS", "parse_formats"]

FORMATS = ("html", "mat", "json", "nc")
DEFAULT_FORMATS = ("html", "mat", "json")


def parse_formats(text: str) -> tuple[str, ...]:
    """``"html,mat"`` -> ``("html", "mat")``; unknown names are a ConfigError.

    Examples
    --------
    >>> parse_formats("json, html")
    ('json', 'html')
    """
    names = tuple(dict.fromkeys(s.strip().lower() for s in str(text).split(",") if s.strip()))
    bad = [n for n in names if n not in FORMATS]
    if bad or not names:
        raise ConfigError("formats", text, f"must be a comma-separated list of {FORMATS}")
    return names


#: the figures being rendered by forked workers (read by :func:`_render_one` in the children)
_PENDING: list = []


def _render_one(i: int) -> bytes:
    return figure_png(_PENDING[i].figure)


def _default_sigterm() -> None:
    """A forked renderer dies quietly of SIGTERM (the pool's way of stopping it) instead of
    inheriting the command's handler, which raises to clean up the command's output; Ctrl-C
    gets Python's usual handler back (the fork happened under :func:`_held_signals`)."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.default_int_handler)


@contextlib.contextmanager
def _held_signals():
    """SIGINT and SIGTERM recorded, not handled, while the pool forks its workers, and
    delivered again to the handlers they had once it is done: a handler that raises (the
    command's clean-up, or Ctrl-C's KeyboardInterrupt) would otherwise run inside an at-fork
    callback, where Python ignores the exception, and the run would go on. (Blocking the
    signals would not do: another thread takes them, and the main thread still runs the
    handler at its next instruction.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list = []
    old = {s: signal.signal(s, lambda signum, frame: got.append(signum))
           for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        for s in dict.fromkeys(got):
            signal.raise_signal(s)


def _render(entries):
    """PNG bytes of each entry's figure, in order: rendered by forked worker processes (they
    inherit the figures, nothing is pickled but the bytes) when the platform forks and this
    is not a daemonic process, else one after the other. The bytes do not depend on which."""
    global _PENDING
    n = min(usable_cores(), len(entries))
    if n < 2 or "fork" not in mp.get_all_start_methods() or mp.current_process().daemon:
        return [figure_png(e.figure) for e in entries]
    _PENDING, pool = list(entries), None
    try:
        with _held_signals():
            pool = mp.get_context("fork").Pool(n, initializer=_default_sigterm)
        return pool.map(_render_one, range(len(entries)), chunksize=1)
    finally:
        _PENDING = []
        if pool is not None:          # also when a held signal raises as it is delivered
            pool.terminate()


def _report(result, folder: Path, summary: dict, svg: bool, progress, timings) -> list[Path]:
    t0 = time.perf_counter()
    entries = study_figures(result)
    figdir = folder / "figures"
    figdir.mkdir(exist_ok=True)
    written, pngs = [], {}
    for i, (e, png) in enumerate(zip(entries, _render(entries), strict=True)):
        if progress is not None:
            progress("figures", i / max(len(entries), 1))
        pngs[e.name] = png
        written.append(atomic_write(figdir / f"{e.name}.png", png))
        if svg:
            p = figdir / f"{e.name}.svg"
            e.figure.savefig(p, format="svg", metadata={"Date": None})
            written.append(p)
    timings["figures"] = time.perf_counter() - t0
    if progress is not None:
        progress("report", 1.0)
    t0 = time.perf_counter()
    page = render_html(result, summary, entries, pngs)
    written.append(atomic_write(folder / "report.html", page))
    timings["report"] = time.perf_counter() - t0
    return written


def write_outputs(result, folder, formats=DEFAULT_FORMATS, *, svg: bool = False, progress=None
                  ) -> dict:
    """Write ``result`` (a StudyResult) into ``folder`` in the given formats.

    Parameters
    ----------
    result : StudyResult
    folder : path
        An existing folder.
    formats : sequence of {"html", "mat", "json", "nc"}
        ``html``: report.html plus figures/*.png (the report embeds the PNGs; *.svg as well
        when ``svg``, off by default: it adds 20-35 % to the figure time); ``json``:
        summary.json; ``mat``: results.mat; ``nc``: results.nc (needs xarray). study.toml
        (the study as run) is always written.
    progress : callable, optional
        ``progress(phase, fraction)``.

    Returns
    -------
    dict
        ``{"files": [paths], "timings_s": {phase: seconds}}``.
    """
    formats = tuple(formats)
    for f in formats:
        if f not in FORMATS:
            raise ConfigError("formats", f, f"must be one of {FORMATS}")
    folder = Path(folder)
    timings, files = {}, []
    t0 = time.perf_counter()
    summary = result.summary()
    files.append(atomic_write(folder / "study.toml", dumps(
        study_to_dict(result.study), header="The study of this run (smartbeam run STUDY.toml "
        "repeats it).")))
    if "json" in formats:
        files.append(write_json(folder / "summary.json", summary))
    timings["summary"] = time.perf_counter() - t0
    for fmt, name, writer in (("mat", "results.mat", write_mat),
                              ("nc", "results.nc", write_netcdf)):
        if fmt in formats:
            if progress is not None:
                progress(name, 0.0)
            t0 = time.perf_counter()
            files.append(writer(folder / name, result))
            timings[fmt] = time.perf_counter() - t0
    if "html" in formats:
        files.extend(_report(result, folder, summary, svg, progress, timings))
    return {"files": files, "timings_s": timings}

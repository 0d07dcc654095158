"""The report figures' shared style: sizes, colours, line styles, fixed margins and the axes
helpers (matplotlib, Agg, no pyplot). See :mod:`smartbeam.report.figures`."""

from __future__ import annotations

import numpy as np

#: width (inches) of a figure that spans the report's text column: 1035 px at DPI, so with its
#: 1 px border it fits the 1040 px column (report.html's body max-width) unscaled
TEXT_WIDTH = 8.63
DPI = 120
MAX_POINTS = 1200            # points per decimated line (min/max pairs over 600 buckets)
FREE = {"color": "0.35", "linestyle": ":", "linewidth": 1.1}
CONTROLLED = {"color": "#1f5fa8", "linestyle": "-", "linewidth": 0.9}
LIMIT = {"color": "#b22222", "linestyle": "--", "linewidth": 0.9}
_FONT = 8
_COLORS = {"none": "0.45", "DVF": "#7a7a00", "H2": "#1f5fa8", "Hinf": "#c0392b",
           "Ks": "#2e8b57", "mu": "#7b3fa0"}
_LABELS = {"none": "free", "DVF": "DVF", "H2": "H$_2$", "Hinf": "H$_\\infty$", "Ks": "Ks",
           "mu": "$\\mu$"}


def new_figure(nrows: int = 1, ncols: int = 1, size=(6.4, 3.2), sharex: bool = True, *,
               right: float = 0.12):
    """A fresh Agg-rendered Figure (not registered with pyplot) and its axes array.

    ``right``: right margin in inches (room for a legend beside the axes).
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=DPI)
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False)
    _layout(fig, nrows, ncols, right)
    for ax in axes.flat:
        _style(ax)
    return fig, axes


def _layout(fig, nrows: int, ncols: int, right: float = 0.12):
    """Fixed margins in inches (constrained layout costs a second per figure)."""
    w, h = fig.get_size_inches()
    left, bottom, top = 0.62, 0.42, 0.24
    gap_w, gap_h = 0.62, 0.34
    fig.subplots_adjust(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h,
                        wspace=gap_w * ncols / max(w - left - right - gap_w * (ncols - 1), 1e-3),
                        hspace=gap_h * nrows / max(h - top - bottom - gap_h * (nrows - 1), 1e-3))


def _style(ax):
    ax.tick_params(labelsize=_FONT - 1, direction="in")
    ax.grid(True, color="0.88", linewidth=0.5)
    ax.set_axisbelow(True)


def _title(ax, text: str):
    """A title as plain text above the axes (ax.set_title's auto-placement is slow)."""
    ax.text(0.0, 1.02, text, transform=ax.transAxes, fontsize=_FONT, ha="left", va="bottom")


def _top_legend(ax, ncol=2):
    """Legend above the axes, right-aligned (it never hides data)."""
    ax.legend(fontsize=_FONT - 1, loc="lower right", bbox_to_anchor=(1.0, 1.0), ncol=ncol,
              frameon=False, borderaxespad=0.1, handlelength=2.2)


def _log_ticks(ax):
    """Decades only: minor ticks on log axes cost more to draw than the curves."""
    from matplotlib.ticker import LogLocator, NullLocator

    for axis in (ax.xaxis, ax.yaxis):
        if axis.get_scale() == "log":
            axis.set_major_locator(LogLocator(base=10.0, numticks=8))
            axis.set_minor_locator(NullLocator())


def _log_omega(omega) -> np.ndarray:
    """Frequencies for a log axis: omega <= 0 (a sweep's point at 0 rad/s) as NaN, so that
    neither axis scales to that point's values (a nominal performance of ~1e-14 at DC would
    otherwise stretch the magnitude axis over 14 empty decades)."""
    w = np.asarray(omega, float)
    return np.where(w > 0, w, np.nan)


def _few_ticks(ax):
    from matplotlib.ticker import MaxNLocator

    ax.yaxis.set_major_locator(MaxNLocator(nbins=4))


def _axes(axes, nrows, ncols, size, right=0.12):
    """Given axes (any array-like of nrows*ncols Axes) or None -> (fig, 2-D array)."""
    if axes is None:
        return new_figure(nrows, ncols, size, right=right)
    arr = np.asarray(axes, dtype=object).reshape(nrows, ncols)
    for ax in arr.flat:
        _style(ax)
    return arr.flat[0].figure, arr


def _one(ax, size=(5.6, 3.0)):
    if ax is None:
        fig, axes = new_figure(1, 1, size)
        return fig, axes[0, 0]
    _style(ax)
    return ax.figure, ax

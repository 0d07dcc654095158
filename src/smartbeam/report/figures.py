"""Figures of a study, drawn like the paper's Figures 6-20 (matplotlib, Agg, no pyplot).

Every function takes ``ax=`` (or ``axes=``) to draw into existing axes and returns the
:class:`matplotlib.figure.Figure`; without it a new Figure is created directly (no pyplot,
no global state: the caller's backend and rcParams are never touched). Styling is explicit
per artist. Long time histories are decimated to a min/max envelope per pixel column, so a
line never has more than a few thousand points and peaks survive.

Conventions (the paper's): free (uncontrolled) beam dotted, controlled beam solid; mu upper
bound dashed, lower bound dotted, unstructured bound solid (Figure 18); sigma-bar(S) solid
against 1/|w_p| dashed (Figure 19); S solid and T dashed (Figure 20).
"""

from __future__ import annotations

import numpy as np

from ._figure_style import (
    _COLORS,
    _FONT,
    _LABELS,
    CONTROLLED,
    DPI,
    FREE,
    LIMIT,
    MAX_POINTS,
    TEXT_WIDTH,
    _axes,
    _few_ticks,
    _log_ticks,
    _one,
    _title,
    _top_legend,
    new_figure,
)
from .figures_frequency import (
    plot_mu,
    plot_performance,
    plot_sensitivity,
    plot_weighted_sensitivity,
)

__all__ = ["decimate", "plot_node_responses", "plot_tip_response", "plot_voltages",
           "plot_mu", "plot_weighted_sensitivity", "plot_sensitivity", "plot_performance",
           "plot_mesh_convergence", "plot_closed_loop_damping", "plot_load_summary",
           "new_figure", "DPI", "TEXT_WIDTH", "MAX_POINTS"]

def decimate(t, y, max_points: int = MAX_POINTS):
    """Min/max envelope of ``y(t)`` with at most about ``max_points`` points.

    The samples are split into ``max_points // 2`` consecutive buckets; each keeps its
    smallest and largest sample, in time order, so the drawn line has the same extremes (and,
    at screen resolution, the same look) as the full one. NaN samples (a diverged run) are
    dropped from the envelope.

    Examples
    --------
    >>> t = np.linspace(0.0, 1.0, 100_001)
    >>> td, yd = decimate(t, np.sin(2 * np.pi * 50 * t), max_points=1000)
    >>> len(td) <= 1000, round(float(yd.max()), 4), round(float(yd.min()), 4)
    (True, 1.0, -1.0)
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    n = y.size
    if n <= max_points:
        return t, y
    nb = max(1, max_points // 2)
    k = -(-n // nb)                          # samples per bucket
    pad = np.full(nb * k, np.nan)
    pad[:n] = y
    rows = pad.reshape(nb, k)
    finite = np.isfinite(rows)
    i_min = np.argmin(np.where(finite, rows, np.inf), axis=1)
    i_max = np.argmax(np.where(finite, rows, -np.inf), axis=1)
    base = np.arange(nb) * k
    pair = np.sort(np.stack([base + i_min, base + i_max], axis=1), axis=1)
    pair = pair[finite.any(axis=1)].ravel()
    idx = pair[np.r_[True, np.diff(pair) != 0]] if pair.size else pair
    return t[idx], y[idx]


def _line(ax, t, y, style, label=None):
    td, yd = decimate(t, y)
    ax.plot(td, yd, label=label, **style)


def _active_nodes(*results):
    """Nodes whose displacement or rotation is not identically zero (skip clamped nodes)."""
    r = results[0]
    keep = []
    for i in range(r.nodes.size):
        if any(np.any(np.nan_to_num(s.displacement[:, i]) != 0)
               or np.any(np.nan_to_num(s.rotation[:, i]) != 0) for s in results):
            keep.append(i)
    return keep


_QUANTITY = {"displacement": ("w", 1e3, "mm"), "rotation": (r"$\theta$", 1e3, "mrad")}


def _history(res, quantity, node):
    return getattr(res, quantity)[:, node]


def plot_node_responses(free, controlled, *, label: str = "H2", axes=None, nodes=None):
    """Figures 6, 8, 10, 12: displacement and rotation of every node, free vs controlled.

    Parameters
    ----------
    free, controlled : SimResult
        The uncontrolled and the controlled run of the same load (same time samples).
    label : str
        Name of the controller ("H2", "Hinf", ...).
    axes : array of Axes, optional
        ``len(nodes)`` x 2 axes (displacement left, rotation right).
    nodes : list of int, optional
        Node indices; default every node that moves (the clamped node is left out).

    Returns
    -------
    matplotlib.figure.Figure
    """
    nodes = _active_nodes(free, controlled) if nodes is None else list(nodes)
    n = max(len(nodes), 1)
    fig, ax = _axes(axes, n, 2, (TEXT_WIDTH, 1.35 * n + 0.6))
    name = _LABELS.get(label, label)
    for row, node in enumerate(nodes):
        for col, q in enumerate(("displacement", "rotation")):
            sym, scale, unit = _QUANTITY[q]
            a = ax[row, col]
            _line(a, free.time, scale * _history(free, q, node), FREE, "free")
            _line(a, controlled.time, scale * _history(controlled, q, node), CONTROLLED, name)
            x = float(free.nodes[node])
            a.set_ylabel(f"{sym} ({unit})", fontsize=_FONT)
            _few_ticks(a)
            _title(a, f"node {node} (x = {x:.3g} m)")
    for a in ax[-1]:
        a.set_xlabel("time (s)", fontsize=_FONT)
    _top_legend(ax[0, 1])
    return fig


def plot_tip_response(free, controlled, *, label: str = "H2", axes=None,
                      quantities=("displacement", "rotation")):
    """Figures 7, 9, 11, 13 (H2) and 14-17 (H-infinity): the free end, free vs controlled.

    Parameters
    ----------
    free, controlled : SimResult
    label : str
    axes : array of Axes, optional
        One per quantity.
    quantities : tuple of {"displacement", "rotation"}

    Returns
    -------
    matplotlib.figure.Figure
    """
    q = tuple(quantities)
    fig, ax = _axes(axes, 1, len(q), (TEXT_WIDTH / 2 * len(q), 2.4))
    node = free.tip_node
    name = _LABELS.get(label, label)
    for col, quantity in enumerate(q):
        sym, scale, unit = _QUANTITY[quantity]
        a = ax[0, col]
        _line(a, free.time, scale * _history(free, quantity, node), FREE, "free")
        _line(a, controlled.time, scale * _history(controlled, quantity, node), CONTROLLED,
              name)
        a.set_ylabel(f"tip {sym} ({unit})", fontsize=_FONT)
        a.set_xlabel("time (s)", fontsize=_FONT)
    _top_legend(ax[0, -1])
    return fig


def plot_voltages(results: dict, *, limit: float | None = None, axes=None):
    """Applied actuator voltages (solid, one colour per patch) against +-limit (red dashed).

    Parameters
    ----------
    results : dict of str to SimResult
        Controller name -> run (one row of axes each).
    limit : float, optional
        Saturation limit (V); default each run's ``voltage_limit``.
    axes : array of Axes, optional
        One per controller.

    Returns
    -------
    matplotlib.figure.Figure
    """
    names = list(results)
    fig, ax = _axes(axes, max(len(names), 1), 1, (TEXT_WIDTH, 1.5 * max(len(names), 1) + 0.5),
                    right=0.9)
    for row, name in enumerate(names):
        r, a = results[name], ax[row, 0]
        lim = r.voltage_limit if limit is None else limit
        for p in range(r.voltage.shape[1]):
            _line(a, r.time, r.voltage[:, p], {"linewidth": 0.8, "color": f"C{p}"},
                  f"patch {p + 1}")
        cmd = float(np.nanmax(np.abs(r.voltage_command))) if r.voltage_command.size else 0.0
        if np.isfinite(lim):
            for s in (1, -1):
                a.axhline(s * lim, **LIMIT)
            a.set_ylim(-1.2 * lim, 1.2 * lim)
        a.set_ylabel("V (V)", fontsize=_FONT)
        _few_ticks(a)
        _title(a, f"{_LABELS.get(name, name)}: commanded peak {cmd:.3g} V, saturated "
                    f"{100 * r.saturated_fraction:.3g} % of samples")
    ax[-1, 0].set_xlabel("time (s)", fontsize=_FONT)
    # beside the first axes, not above them: the title takes the line above
    ax[0, 0].legend(fontsize=_FONT - 1, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                    frameon=False, borderaxespad=0.0, handlelength=1.6)
    return fig


def plot_mesh_convergence(convergence: dict, *, ax=None):
    """Relative change of the first natural frequencies against the finest mesh.

    Parameters
    ----------
    convergence : dict of int to array
        Number of elements -> natural frequencies (Hz) of the first modes.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, a = _one(ax, (4.6, 2.8))
    ns = sorted(int(k) for k in convergence)
    ref = np.asarray(convergence[ns[-1]], float)
    for m in range(ref.size):
        err = [abs(float(convergence[n][m]) / ref[m] - 1.0) if len(convergence[n]) > m
               else np.nan for n in ns[:-1]]
        err = np.where(np.asarray(err) > 0, err, np.nan)
        a.loglog(ns[:-1], err, marker="o", markersize=3, linewidth=1.0, label=f"mode {m + 1}")
    a.set_xlabel("elements", fontsize=_FONT)
    a.set_ylabel(f"|f / f({ns[-1]} el.) - 1|", fontsize=_FONT)
    _log_ticks(a)
    a.legend(fontsize=_FONT - 1, frameon=False)
    return fig


def plot_closed_loop_damping(modes: dict, *, ax=None, max_hz=None):
    """Damping ratio of each closed-loop mode against its frequency, one marker per controller.

    Parameters
    ----------
    modes : dict of str to sequence of (frequency_hz, damping_ratio)

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, a = _one(ax, (4.6, 2.8))
    markers = {"none": "o", "DVF": "s", "H2": "^", "Hinf": "v", "Ks": "D", "mu": "P"}
    for name, pairs in modes.items():
        p = np.asarray(pairs, float).reshape(-1, 2)
        p = p[(p[:, 0] > 0) & np.isfinite(p[:, 1]) & (p[:, 1] > 0)]
        if max_hz is not None:
            p = p[p[:, 0] <= max_hz]
        a.loglog(p[:, 0], p[:, 1], linestyle="none", marker=markers.get(name, "x"),
                 markersize=4, color=_COLORS.get(name), markerfacecolor="none",
                 label=_LABELS.get(name, name))
    a.set_xlabel("frequency (Hz)", fontsize=_FONT)
    a.set_ylabel(r"damping ratio $\zeta$", fontsize=_FONT)
    _log_ticks(a)
    a.legend(fontsize=_FONT - 1, frameon=False)
    return fig


def plot_load_summary(values: dict, *, ax=None, ylabel="tip RMS (mm)", scale=1e3):
    """Grouped bars: one group per load, one bar per controller.

    Parameters
    ----------
    values : dict of str to dict of str to float
        Load name -> controller name -> value (e.g. tip RMS in m).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, a = _one(ax, (6.0, 2.6))
    loads = list(values)
    ctrls = list(dict.fromkeys(c for v in values.values() for c in v))
    width = 0.8 / max(len(ctrls), 1)
    x = np.arange(len(loads))
    for j, c in enumerate(ctrls):
        h = [scale * float(values[ld].get(c, np.nan)) for ld in loads]
        a.bar(x + (j - (len(ctrls) - 1) / 2) * width, h, width, color=_COLORS.get(c),
              label=_LABELS.get(c, c))
    a.set_xticks(x, [ld.replace("_", " ") for ld in loads], fontsize=_FONT)
    a.set_ylabel(ylabel, fontsize=_FONT)
    a.legend(fontsize=_FONT - 1, frameon=False, ncol=len(ctrls))
    return fig

"""Frequency-domain figures of a study: mu bounds (the paper's Figure 18), the weighted
sensitivity (Figure 19), S and T (Figure 20) and the performance curves (matplotlib, Agg,
no pyplot; conventions in :mod:`smartbeam.report.figures`)."""

from __future__ import annotations

import numpy as np

from ._figure_style import _COLORS, _FONT, _LABELS, _log_omega, _log_ticks, _one, _title

__all__ = ["plot_mu", "plot_weighted_sensitivity", "plot_sensitivity", "plot_performance"]


def _frequency_axes(ax, band, omega):
    """(figure, axes, frequencies for a log axis) of a frequency-domain figure, with the
    performance band shaded."""
    fig, a = _one(ax)
    _band(a, band)
    return fig, a, _log_omega(omega)


def _band(ax, band):
    if band is not None:
        ax.axvspan(band[0], band[1], color="#f3efe0", zorder=0, linewidth=0)


def plot_mu(omega, upper, lower, unstructured=None, *, ax=None, band=None,
            title="robust stability"):
    """Figure 18: mu upper bound (dashed), lower bound (dotted), unstructured bound (solid).

    Parameters
    ----------
    omega : array (rad/s)
    upper, lower : array
        Bounds on mu of the Delta channels of the closed loop at each frequency.
    unstructured : array, optional
        sigma-bar of the same matrix (the bound for unstructured complex uncertainty).
    ax : Axes, optional
    band : (low, high), optional
        Shade a band (rad/s).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, a = _one(ax)
    w = _log_omega(omega)
    _band(a, band)
    if unstructured is not None:
        a.loglog(w, unstructured, color="k", linewidth=1.0, label=r"$\bar\sigma$ (unstructured)")
    a.loglog(w, upper, color="#1f5fa8", linestyle="--", linewidth=1.2, label=r"$\mu$ upper")
    lo = np.where(np.asarray(lower, float) > 0, lower, np.nan)
    a.loglog(w, lo, color="#c0392b", linestyle=":", linewidth=1.4, label=r"$\mu$ lower")
    a.axhline(1.0, color="0.5", linewidth=0.7)
    a.set_xlabel(r"$\omega$ (rad/s)", fontsize=_FONT)
    a.set_ylabel(r"$\mu_\Delta$", fontsize=_FONT)
    _log_ticks(a)
    _title(a, title)
    a.legend(fontsize=_FONT - 1, frameon=False)
    return fig


def plot_weighted_sensitivity(omega, S_max, inv_weight, *, ax=None, label="Hinf", band=None):
    """Figure 19: sigma-bar(S) (solid) below 1/|w_p| (dashed) means nominal performance.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, a, omega = _frequency_axes(ax, band, omega)
    a.loglog(omega, S_max, color=_COLORS.get(label, "#1f5fa8"), linewidth=1.1,
             label=rf"$\bar\sigma(S)$, {_LABELS.get(label, label)}")
    a.loglog(omega, inv_weight, color="k", linestyle="--", linewidth=1.0, label=r"$1/|w_p|$")
    a.set_xlabel(r"$\omega$ (rad/s)", fontsize=_FONT)
    a.set_ylabel("magnitude", fontsize=_FONT)
    _log_ticks(a)
    a.legend(fontsize=_FONT - 1, frameon=False)
    return fig


def plot_sensitivity(omega, S_max, T_max, *, S_min=None, T_min=None, ax=None, label="Hinf"):
    """Figure 20: singular values of S (solid) and T (dashed); the smallest ones thinner.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, a = _one(ax)
    omega = _log_omega(omega)
    a.loglog(omega, S_max, color="#1f5fa8", linewidth=1.1, label=r"$\bar\sigma(S)$")
    a.loglog(omega, T_max, color="#c0392b", linestyle="--", linewidth=1.1,
             label=r"$\bar\sigma(T)$")
    if S_min is not None:
        a.loglog(omega, S_min, color="#1f5fa8", linewidth=0.6, label=r"$\underline{\sigma}(S)$")
    if T_min is not None:
        a.loglog(omega, np.where(np.asarray(T_min) > 0, T_min, np.nan), color="#c0392b",
                 linestyle="--", linewidth=0.6, label=r"$\underline{\sigma}(T)$")
    a.set_xlabel(r"$\omega$ (rad/s)", fontsize=_FONT)
    a.set_ylabel("singular value", fontsize=_FONT)
    _log_ticks(a)
    _title(a, _LABELS.get(label, label))
    a.legend(fontsize=_FONT - 1, frameon=False, ncol=2)
    return fig


def plot_performance(omega, nominal, upper=None, lower=None, *, ax=None, band=None,
                     label="Hinf"):
    """Nominal performance sigma-bar(w_p S) (solid) and robust-performance mu bounds.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, a, omega = _frequency_axes(ax, band, omega)
    a.loglog(omega, nominal, color="k", linewidth=1.0, label="nominal performance")
    if upper is not None:
        a.loglog(omega, upper, color="#1f5fa8", linestyle="--", linewidth=1.2,
                 label=r"robust performance $\mu$ upper")
    if lower is not None:
        lo = np.where(np.asarray(lower, float) > 0, lower, np.nan)
        a.loglog(omega, lo, color="#c0392b", linestyle=":", linewidth=1.4,
                 label=r"robust performance $\mu$ lower")
    a.axhline(1.0, color="0.5", linewidth=0.7)
    a.set_xlabel(r"$\omega$ (rad/s)", fontsize=_FONT)
    _title(a, _LABELS.get(label, label))
    a.legend(fontsize=_FONT - 1, frameon=False)
    _log_ticks(a)
    return fig

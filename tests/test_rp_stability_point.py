"""Robust performance implies robust stability: a destabilizing perturbation of the
uncertainty channels alone is a lower bound on the robust-performance mu, also where the
frequency grid misses the real-parameter kink it sits on."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import smartbeam as sb
from smartbeam.errors import ConfigError, Failure
from smartbeam.robust._stability_point import stability_point
from smartbeam.robust.mu_sweep import sweep_system
from smartbeam.systems.freqresp import freqresp
from test_mu_interval import spike_loop

RS = [sb.RealRepeated(1)]
RP = [sb.RealRepeated(1), sb.ComplexFull(1, 1)]


def _rp_loop(eps=0.05):
    """The spike loop (exact real mu 2 at w_c, 0 elsewhere but DC) with a decoupled
    performance channel of gain ``eps``: the exact robust-performance mu is 2 at w_c (a
    coupling to the complex block would make it continuous, and a grid would see it)."""
    (A, B, C, D), wc, _ = spike_loop()
    Bp = np.hstack([B, 0 * B])
    Cp = np.vstack([C, 0 * C])
    Dp = np.array([[0.0, 0.0], [0.0, eps]])
    return (A, Bp, Cp, Dp), (A, B, C, D), wc


def _at(sys):
    return lambda w: (np.asarray(sys[3], complex) if not np.isfinite(w)
                      else freqresp(sys, [w])[..., 0])


def test_the_grid_misses_the_kink_the_stability_point_does_not():
    sysrp, Md, wc = _rp_loop()
    blind = sweep_system(sysrp, RP)
    assert blind.peak_upper < 1.0            # the grid alone: far below the exact 2
    known = stability_point(Md, _at(sysrp), ["p"], RS, RP, None, 1e-3, 10.0)
    assert known is not None and abs(known[0] - wc) < 1e-6 * wc
    w, b = known
    assert abs(b.lower - 2.0) < 1e-6 and b.upper >= b.lower
    M = _at(sysrp)(w)
    smin = np.linalg.svd(np.eye(2) - M @ b.perturbation, compute_uv=False)[-1]
    assert smin < 1e-8                       # the perturbation makes I - M Delta singular
    assert b.perturbation[1, 1] == 0         # the performance block at 0
    sw = sweep_system(sysrp, RP, known=known)
    assert sw.peak_lower >= 2.0 * (1 - 1e-6)
    assert sw.peak_upper >= sw.peak_lower


def test_a_stability_margin_gives_the_same_point_and_a_foreign_one_is_refused():
    sysrp, Md, wc = _rp_loop()
    searched = stability_point(Md, _at(sysrp), ["p"], RS, RP, None, 1e-3, 10.0)
    margin = SimpleNamespace(destabilizing_delta={"p": float(searched[1].perturbation[0, 0].real)},
                             critical_frequency=searched[0])
    given = stability_point(Md, _at(sysrp), ["p"], RS, RP, margin, 1e-3, 10.0)
    assert given[0] == searched[0] and abs(given[1].lower - searched[1].lower) < 1e-12
    wrong = SimpleNamespace(destabilizing_delta={"p": 0.1}, critical_frequency=wc)
    with pytest.raises(ConfigError, match="stability"):
        stability_point(Md, _at(sysrp), ["p"], RS, RP, wrong, 1e-3, 10.0)
    other = SimpleNamespace(destabilizing_delta={"q": -0.5}, critical_frequency=wc)
    with pytest.raises(ConfigError, match="channels: p"):
        stability_point(Md, _at(sysrp), ["p"], RS, RP, other, 1e-3, 10.0)
    none = SimpleNamespace(destabilizing_delta=None, critical_frequency=np.nan)
    assert stability_point(Md, _at(sysrp), ["p"], RS, RP, none, 1e-3, 10.0) is None
    assert stability_point(Md, _at(sysrp), ["p"], RS, RP, False, 1e-3, 10.0) is None
    for bad in (True, "robstab"):
        with pytest.raises(ConfigError, match="robstab's result"):
            stability_point(Md, _at(sysrp), ["p"], RS, RP, bad, 1e-3, 10.0)


def test_the_study_reruns_a_performance_result_its_stability_result_contradicts(monkeypatch):
    from smartbeam.study import mu_phase, mu_tasks

    assert mu_tasks.contradicts(SimpleNamespace(peak_lower=0.5), SimpleNamespace(peak_upper=0.4))
    assert not mu_tasks.contradicts(SimpleNamespace(peak_lower=0.4),
                                    SimpleNamespace(peak_upper=0.4))
    assert not mu_tasks.contradicts(Failure("ConvergenceError", "x"),
                                    SimpleNamespace(peak_upper=0.4))
    margin, calls = SimpleNamespace(peak_lower=0.5), []

    def fake(kind, *args):
        calls.append(kind)
        if kind == "rs":
            return margin, None, None
        if kind == "rp":
            return SimpleNamespace(peak_upper=0.4), None
        assert kind == ("rp", margin)            # the re-run gets the stability result
        return SimpleNamespace(peak_upper=0.6), None

    monkeypatch.setattr(mu_phase, "_task", fake)
    with mu_phase.MuPhase(1) as phase:
        phase.submit(None, {"K": np.zeros((1, 1))}, None, None)
        rs, _, perf = phase.results({})
    assert perf["K"].peak_upper == 0.6 and calls == ["rs", "rp", ("rp", margin)]


@pytest.mark.slow
def test_paper_loop_with_no_performance_weight_is_its_stability_mu():
    """With w_p = 0 the robust-performance mu is the robust-stability one: its peak bracket
    contains robstab's proven lower bound (the grid alone put the upper peak below it)."""
    model = sb.assemble(sb.paper_beam())
    K = sb.hinfsyn(sb.plant(model), backoff=1.05).K
    up = sb.uncertain_plant(model, sb.ParametricUncertainty(mass=0.1, damping=0.3,
                                                            stiffness=0.1))
    rs = sb.robstab(up, K)
    rp = sb.robust_performance(up, K, 0.0, stability=rs)
    assert rp.peak_lower >= rs.peak_lower * (1 - 1e-9)
    assert rp.peak_upper >= rp.peak_lower
    assert "destabilizing perturbation of the uncertainty channels" in " ".join(rp.notes)

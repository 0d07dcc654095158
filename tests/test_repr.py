"""Readable results: every result class prints a short summary, never array contents."""

from __future__ import annotations

import functools
import subprocess
import sys
import warnings

import numpy as np
import pytest

import smartbeam as sb
from smartbeam._summary_repr import MAX_LINES, NOT_BUILT, Summary, peek


def _g(x) -> str:
    return f"{float(x):.4g}"


def check(obj, *numbers: str) -> str:
    """The shared contract; returns the text for further checks."""
    text = repr(obj)
    assert str(obj) == text
    lines = text.splitlines()
    assert 1 <= len(lines) <= MAX_LINES, text
    assert "[[" not in text and "array([" not in text, text
    assert text.startswith(type(obj).__name__ + ":"), text
    for n in numbers:
        assert n in text, (n, text)
    h = obj._repr_html_()
    assert isinstance(h, str) and h.startswith("<") and type(obj).__name__ in h
    return text


@pytest.fixture(scope="module")
def model():
    return sb.assemble(sb.paper_beam(n_elements=4)).reduced(2)


@pytest.fixture(scope="module")
def P(model):
    return sb.plant(model)


@pytest.fixture(scope="module")
def h2(P):
    return sb.h2syn(P)


@pytest.fixture(scope="module")
def hinf(P):
    return sb.hinfsyn(P, backoff=1.05)


@pytest.fixture(scope="module")
def up(model):
    return sb.uncertain_plant(model, sb.ParametricUncertainty(mass=0.1, damping=0.3,
                                                              stiffness=0.1))


@pytest.fixture(scope="module")
def margin(up, hinf):
    return sb.robstab(up, hinf.K)


@pytest.fixture(scope="module")
def perf(up, hinf):
    from smartbeam.beam.paper import paper_weight

    return sb.robust_performance(up, hinf.K, paper_weight(), omega=[1.0, 20.8, 130.0],
                                 band_rad_s=(10.0, 200.0))


def test_stability_margin(margin):
    lo, hi = margin.margin
    text = check(margin, f"[{_g(lo)}, {_g(hi)}]", f"{100 * lo:.4g} %", f"{100 * hi:.4g} %",
                 _g(margin.critical_frequency), "(verified)", "stiffness", "rad/s",
                 f"array({margin.upper.size},) peak")
    assert "robustly stable" in text.splitlines()[0]
    # sigma_peak is the unstructured bound, not a frequency; where the grid's curve stays
    # below it, its own peak is named as the curve's (a new-user review read 826.4 beside
    # a row "sigma_max ... peak 825.8" as a contradiction)
    flat = " ".join(text.split())
    assert f"the unstructured bound ||M||_inf is {_g(margin.sigma_peak)}" in flat
    k = int(np.argmax(margin.sigma_max))
    if not np.isclose(margin.sigma_max[k], margin.sigma_peak, rtol=1e-12, atol=0):
        assert f"the grid's sigma_max peaks at {_g(margin.sigma_max[k])}" in flat
    assert "the curves below: at the grid points" in flat


def test_robust_performance(perf):
    check(perf, _g(perf.peak_upper), _g(perf.nominal_peak), "band 10..200 rad/s",
          f"array({perf.omega.size},) peak")


def test_sampled_robustness(up, hinf, margin):
    s = sb.sample_robustness(up, hinf.K, n=12, margin=margin)
    check(s, f"{s.n_unstable} of 12 samples unstable", "deltas: ", "array(12, 3)",
          "consistent = True")


def test_sampled_robustness_without_performance_counts_nan_and_inf(up, hinf, margin):
    """performance=False: NaN for the stable samples, inf for the unstable ones; the summary
    counts both kinds (it used to print "all inf") and says performance was not computed."""
    s = sb.sample_robustness(up, hinf.K, n=40, seed=1, box=1.5 * margin.margin[1],
                             performance=False)
    n_nan, n_inf = int(np.isnan(s.performance).sum()), int(np.isinf(s.performance).sum())
    assert n_nan and n_inf
    check(s, f"no finite value ({n_nan} NaN, {n_inf} inf)")
    assert "not computed (performance=False)" in " ".join(repr(s).split())


def test_array_text_names_each_kind_of_non_finite_value():
    from smartbeam._summary_repr import array_text

    assert array_text(np.array([np.nan, np.inf, np.inf])) == "array(3,) no finite value " \
        "(1 NaN, 2 inf)"
    assert array_text(np.full(2, np.nan)) == "array(2,) all NaN"
    assert array_text(np.array([1.0, -np.inf, 2.0]), mode="max") == "array(3,) max 2 (1 -inf)"


def test_mu_bounds():
    b = sb.mussv(np.array([[1.0, 2.0], [3.0, 4.0]]), [sb.ComplexFull(1, 1),
                                                     sb.ComplexFull(1, 1)])
    check(b, f"[{_g(b.lower)}, {_g(b.upper)}]", "ComplexFull(1x1)", b.method)


def test_mu_response(up, hinf):
    nd = up.n_delta
    N = sb.lft(up, hinf.K)
    r = sb.mu_response((N.A, N.B[:, :nd], N.C[:nd], N.D[:nd, :nd]), up.blocks,
                       np.geomspace(1.0, 1e3, 30))
    check(r, _g(r.peak_upper), _g(r.peak_frequency), "upper:", "RealRepeated(2)")


def test_hinf_result(hinf):
    lo, hi = hinf.gamma_bracket
    check(hinf, _g(hinf.gamma), _g(hinf.achieved), f"{lo:.6g}", f"{hi:.6g}",
          f"controller order {hinf.K.nstates}", f"after {hinf.iterations} gamma iterations",
          "StateSpace: 4 states, 4 inputs, 4 outputs", "u = K y")


def test_h2_result(h2):
    check(h2, _g(h2.norm), f"controller order {h2.K.nstates}", "F, L:")


def test_sim_result(model, h2):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = sb.simulate(model, sb.Impulse(), controller=h2.K, t_end=0.1, dt=1e-3)
    check(r, f"{r.time.size} samples", _g(r.peak("tip")), "voltage:", "V at")


def test_generalized_plant(P):
    check(P, f"{P.sys.nstates} states", f"w {P.nw}, u {P.nu} -> z {P.nz}, y {P.ny}",
          "voltage measurement")


def test_study_result(model, P, up, h2, hinf, margin, perf):
    from smartbeam.errors import Failure
    from smartbeam.study import result as R

    sim = sb.simulate(model, sb.Impulse(), t_end=0.05, dt=1e-3)
    load = R.LoadOutcome(sim, 1e-3, 5e-4, 2.5, 1.5, 100.0, 120.0, 0.0)
    ctrl = {"none": R.ControllerOutcome("none", None, 0, True, np.zeros(4), (), 1.0, 2.0),
            "Hinf": R.ControllerOutcome("Hinf", hinf.K, 4, True, np.zeros(8), (), 0.5, 0.03)}
    res = R.StudyResult(
        study=None, model=model, truth_model=model, frequencies_hz=np.array([3.3, 20.7]),
        truth_frequencies_hz=np.array([3.3, 20.7]), mesh_convergence={}, plant=P,
        uncertain=up, hinf_plant=None, weight=None, h2=h2, hinf=hinf, controllers=ctrl,
        robust_stability={"Hinf": margin,
                          "H2": Failure("ConvergenceError", "mu sweep timed out")},
        performance={"Hinf": perf}, sensitivity={}, sampling={},
        loads={"impulse": {"none": load, "Hinf": load}},
        spillover={"Hinf": R.SpilloverVerdict(True, -1.0, 8)},
        claims=(R.Claim("holds", True, ""), R.Claim("a claim that fails", False, "")),
        assumptions=(), timings_s={"model": 1.0, "design": 2.0}, provenance={},
        errors={"DVF": Failure("AssumptionError", "design failed")})
    check(res, "1 of 2 claims hold", "1 errors", f"[{_g(margin.margin[0])}, ",
          "timed out", "a claim that fails", "Hinf 2.5x", _g(h2.norm), _g(hinf.gamma))


def test_summary_is_capped_and_html_is_escaped():
    s = Summary("Big: <x>")
    for i in range(40):
        s.row(f"r{i}", "v & w")
    lines = s.render().splitlines()
    assert len(lines) == MAX_LINES and "more lines" in lines[-1]
    assert "&lt;x&gt;" in s.html() and "&amp;" in s.html()


def test_repr_never_raises():
    from smartbeam.robust.margins import StabilityMargin

    broken = object.__new__(StabilityMargin)          # no fields at all
    text = repr(broken)
    assert text.startswith("StabilityMargin (summary unavailable") and "margin" in text
    assert broken._repr_html_().startswith("<")


def test_peek_does_not_build_lazy_fields():
    calls = []

    class Lazy:
        plain = 1

        @property
        def K(self):
            calls.append("K")
            return "built"

        @functools.cached_property
        def sys(self):
            calls.append("sys")
            return "built"

    o = Lazy()
    assert peek(o, "K") is NOT_BUILT and peek(o, "sys") is NOT_BUILT and calls == []
    assert peek(o, "plain") == 1
    o._K = "cached"
    assert peek(o, "K") == "cached"
    _ = o.sys
    assert peek(o, "sys") == "built" and calls == ["sys"]


def test_repr_imports_neither_control_nor_matplotlib():
    code = ("import sys, numpy as np, smartbeam as sb; "
            "b = sb.mussv(np.array([[1., 2.], [3., 4.]]), [sb.ComplexFull(1, 1)] * 2); "
            "repr(b); b._repr_html_(); "
            "print([m for m in ('control', 'matplotlib') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]", out.stderr


def test_structural_model():
    full = sb.assemble(sb.paper_beam(n_elements=4))
    f = full.natural_frequencies(4)
    check(full, "8 physical DOFs", "4 euler-bernoulli elements", _g(f[0]), _g(f[3]),
          "dense 8 x 8", "identity")
    model = full.reduced(2)
    check(model, "2 modal coordinates", "array(8, 2)")


def test_uncertain_plants(model, up):
    check(up, "24 x 24 Delta" if model.n_coords == 8 else f"{up.n_delta} x {up.n_delta}",
          "mass +-10 %", "damping +-30 %", "stiffness +-10 %", "GeneralizedPlant")
    pu = sb.uncertain_plant(model, sb.PhysicalUncertainty({"material.density": 0.05}))
    d = pu.parameters[0]
    check(pu, "PhysicalUncertainPlant", f"material.density {d.nominal:.4g} +- "
          f"{d.half_width:.4g} kg/m^3")


def test_mu_scalings():
    b = sb.mussv(np.array([[1.0, 2.0], [3.0, 4.0]]), [sb.RealRepeated(1),
                                                     sb.ComplexFull(1, 1)])
    ev = np.linalg.eigvalsh(b.scalings.D_right)
    check(b.scalings, "D_left (2, 2)", f"eigenvalues {_g(ev.min())} .. {_g(ev.max())}",
          "certifies mu(M) <= beta")


def test_exports():
    assert sb.RobustPerformance.__name__ == "RobustPerformance"
    assert sb.SampledRobustness.__name__ == "SampledRobustness"
    assert {"RobustPerformance", "SampledRobustness"} <= set(sb.__all__)


def test_assumption_report_prints_each_item_and_why_one_fails():
    P = sb.plant(sb.assemble(sb.paper_beam()).reduced(1))
    ok = sb.check_assumptions(P)
    text = repr(ok)
    assert text.splitlines()[0] == "AssumptionReport: every assumption holds"
    assert "D12 rank:" in text and "items=" not in text       # not a dataclass dump
    A, B, C, D = (np.zeros((1, 1)) - 1, np.ones((1, 2)), np.ones((2, 1)), np.zeros((2, 2)))
    bad = sb.check_assumptions((A, B, C, D), 1, 1)            # D12 = 0, D21 = 0
    text = repr(bad)
    assert "assumptions fail" in text.splitlines()[0] and "FAILS:" in text
    assert len(text.splitlines()) <= 20

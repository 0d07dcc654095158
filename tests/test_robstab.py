"""Robust stability margins against exact margins, and the Monte Carlo cross-check.

The exact margin of a one-mode beam under filtered velocity feedback is derived here without
the package: with m' = m(1 + p_M d_M), c' = c(1 + p_L d_L), k' = k(1 + p_K d_K), the closed loop
m' s^2 + c' s + k' + g s F(s) = 0, F(s) = wf^2 / (s^2 + 2 zf wf s + wf^2), has a root at s = j w
iff  c' = -g Re F(jw)  and  k' - m' w^2 = g w Im F(jw). For each w the first fixes d_L, the
second is one linear equation in (d_M, d_K) whose smallest max-norm solution is
|gamma| / (|alpha| + |beta|). Since roots move continuously while m' > 0, the margin is the
minimum over w of max(|d_L|, |gamma| / (|alpha| + |beta|)), together with 1/p_K (k' = 0 at
w = 0) and 1/p_M (m' = 0, roots at infinity).
"""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import brentq, minimize_scalar

import smartbeam as sb
from smartbeam.errors import AssumptionError, ConfigError

BOX = sb.ParametricUncertainty(mass=0.3, damping=0.5, stiffness=0.3)


def filtered_velocity_feedback(model, g=1.0, wf_ratio=1.3, zf=0.2):
    """u = v h F(s) v^T y on the patches' common direction v; returns (K, g, wf, zf).

    With collocated rate sensors (sensor_charge_matrix = -actuator_matrix^T, section.py) the
    loop adds the force -g F(s) q' to the first mode, g = -h (B v)(v^T S) G_S > 0.
    """
    B, S, GS = model.actuator_matrix, model.sensor_charge_matrix, model.spec.sensor_gain
    v = (B[0] / np.linalg.norm(B[0]))[:, None]
    h = g / -((B[0] @ v).item() * (v.T @ S[:, :1]).item() * GS)
    wf = wf_ratio * np.sqrt(model.K[0, 0] / model.M[0, 0])
    F = ct.ss(ct.tf([h * wf**2], [1.0, 2 * zf * wf, wf**2]))
    return ct.ss(F.A, F.B @ v.T, v @ F.C, np.zeros((4, 4))), g, wf, zf


@pytest.fixture(scope="module")
def one_mode():
    model = sb.assemble(sb.paper_beam()).reduced(1)
    K, g, wf, zf = filtered_velocity_feedback(model)
    return model, sb.uncertain_plant(model, BOX), K, (g, wf, zf)


def _char_poly(model, params, d):
    g, wf, zf = params
    m = model.M[0, 0] * (1 + BOX.mass * d[0])
    c = model.D[0, 0] * (1 + BOX.damping * d[1])
    k = model.K[0, 0] * (1 + BOX.stiffness * d[2])
    return np.polyadd(np.polymul([m, c, k], [1.0, 2 * zf * wf, wf**2]), [g * wf**2, 0.0])


def _terms(model, params, w):
    """(|d_L|, smallest max(|d_M|, |d_K|)) that put a closed-loop root at s = j w (w > 0)."""
    g, wf, zf = params
    m, c, k = model.M[0, 0], model.D[0, 0], model.K[0, 0]
    F = wf**2 / (wf**2 - w**2 + 2j * zf * wf * w)
    d_l = (-g * F.real - c) / (c * BOX.damping)
    gamma = -k + m * w**2 + g * w * F.imag
    return abs(d_l), abs(gamma) / (m * BOX.mass * w**2 + k * BOX.stiffness)


def exact_size(model, params, w):
    """Smallest max|delta| that puts a closed-loop root at s = j w (w > 0)."""
    return max(_terms(model, params, w))


def exact_margin(model, params):
    m, k = model.M[0, 0], model.K[0, 0]

    def size(w):
        return exact_size(model, params, w)

    w = np.linspace(0.01, 20.0, 40_000) * np.sqrt(k / m)
    vals = np.array([size(x) for x in w])
    i = int(np.argmin(vals))
    r = minimize_scalar(size, bounds=(w[i - 1], w[i + 1]), method="bounded",
                        options={"xatol": 1e-12})
    best = (r.fun, r.x)
    # the minimum may sit at the kink where the two terms of exact_size are equal, which
    # the bounded scalar search resolves only to ~1e-7: solve for the kink itself
    def kink(x):
        a, b = _terms(model, params, x)
        return a - b

    lo, hi = w[max(i - 2, 0)], w[min(i + 2, w.size - 1)]
    if kink(lo) * kink(hi) < 0:
        x = brentq(kink, lo, hi, xtol=1e-14, rtol=1e-15)
        best = min(best, (size(x), x))
    return min(best[0], 1 / BOX.mass, 1 / BOX.stiffness), best[1]


@pytest.fixture(scope="module")
def one_mode_margin(one_mode):
    _, up, K, _ = one_mode
    return sb.robstab(up, K, omega=np.linspace(20.0, 45.0, 13), full_curves=True)


def test_margin_brackets_the_exact_margin(one_mode, one_mode_margin):
    model, _, _, params = one_mode
    a_star, w_star = exact_margin(model, params)
    lo, hi = one_mode_margin.margin
    assert lo <= a_star * (1 + 1e-6)           # certified: no smaller destabilizing set
    assert hi >= a_star * (1 - 1e-9)           # attained by an actual destabilizing set
    assert hi <= a_star * (1 + 1e-2) and lo >= a_star * (1 - 1e-2)   # and both are tight
    assert one_mode_margin.critical_frequency == pytest.approx(w_star, rel=1e-3)
    assert one_mode_margin.robustly_stable is False and one_mode_margin.physical is True


def test_destabilizing_set_puts_a_root_on_the_axis(one_mode, one_mode_margin):
    model, _, _, params = one_mode
    m = one_mode_margin
    d = [m.destabilizing[c] for c in ("mass", "damping", "stiffness")]
    assert max(map(abs, d)) == pytest.approx(m.margin[1], rel=1e-9)
    roots = np.roots(_char_poly(model, params, d))        # independent of the package
    k = np.argmin(np.abs(roots - 1j * m.critical_frequency))
    assert abs(roots[k] - 1j * m.critical_frequency) < 1e-6 * m.critical_frequency
    assert m.verification["verified"] and m.verification["pole_distance"] < 1e-9
    pct = m.destabilizing_percent
    assert_allclose([pct["mass"], pct["damping"], pct["stiffness"]],
                    [100 * BOX.mass * d[0], 100 * BOX.damping * d[1], 100 * BOX.stiffness * d[2]])


def test_no_instability_strictly_inside_the_certified_margin(one_mode, one_mode_margin):
    """Brute force over the box of half-width 0.999 * margin: vertices and 3000 points."""
    model, _, _, params = one_mode
    a = 0.999 * one_mode_margin.margin[0]
    rng = np.random.default_rng(7)
    pts = np.vstack([np.array(np.meshgrid(*[[-a, a]] * 3)).reshape(3, -1).T,
                     rng.uniform(-a, a, (3000, 3))])
    worst = max(np.roots(_char_poly(model, params, d)).real.max() for d in pts)
    assert worst < 0


def test_figure_18_curves_bracket_the_exact_mu(one_mode, one_mode_margin):
    """mu(w) = 1 / (smallest destabilizing max|delta| with a root at j w), from the closed
    form above; full_curves gives both bounds at every frequency."""
    model, _, _, params = one_mode
    m = one_mode_margin
    assert m.omega[0] == 0.0 and np.all(np.diff(m.omega) > 0)
    exact = np.array([1 / exact_size(model, params, w) for w in m.omega[1:]])
    assert np.all(m.upper[1:] >= exact * (1 - 1e-6))
    assert np.all(m.lower[1:] >= 0.98 * exact) and np.all(m.lower[1:] <= exact * (1 + 1e-9))
    assert m.upper[0] == pytest.approx(BOX.stiffness, rel=1e-6)   # k' = 0 at w = 0
    assert np.all(m.upper <= m.sigma_max * (1 + 1e-6))
    assert m.sigma_peak >= m.peak_upper
    assert any("design model" in n for n in m.notes)


def test_mass_loss_is_critical_at_infinite_frequency():
    """Velocity feedback stays stable for every positive M, D, K: with mass uncertainty only,
    the loop is lost when the mass vanishes (roots escape to infinity), at d_M = -1/p_M."""
    model = sb.assemble(sb.paper_beam()).reduced(2)
    up = sb.uncertain_plant(model, sb.ParametricUncertainty(mass=0.4))
    m = sb.robstab(up, 0.2 * np.eye(4), omega=[10.0, 100.0, 1000.0])
    assert_allclose(m.margin, [2.5, 2.5], rtol=1e-6)
    assert m.critical_frequency == np.inf and m.physical is False
    assert m.destabilizing["mass"] == pytest.approx(-2.5, rel=1e-6)
    assert m.verification["verified"]
    # the three-point grid misses both lightly damped modes, and the result says so
    assert any("does not resolve" in n for n in m.notes)


def test_robstab_argument_errors(one_mode):
    _, up, K, _ = one_mode
    with pytest.raises(AssumptionError, match="does not stabilize"):
        sb.robstab(up, -1e4 * np.eye(4))             # positive rate feedback: negative damping
    with pytest.raises(ConfigError, match="4 x 4"):
        sb.robstab(up, np.eye(3))
    with pytest.raises(ConfigError, match="UncertainPlant"):
        sb.robstab(up.nominal, K)


@pytest.mark.parametrize("omega", [[-1.0, 2.0], [np.nan], [0.0, np.inf], "abc"])
def test_bad_frequency_grid_is_a_config_error_naming_it(one_mode, omega):
    """As for mu_response: negative or NaN frequencies are refused, with the value passed
    (they used to be dropped silently, and a grid left empty was reported as [])."""
    from smartbeam.beam.paper import paper_weight

    _, up, K, _ = one_mode
    for f in (lambda: sb.robstab(up, K, omega=omega),
              lambda: sb.robust_performance(up, K, paper_weight(), omega=omega)):
        with pytest.raises(ConfigError, match="omega") as e:
            f()
        assert "array([]" not in str(e.value)


def test_sampling_agrees_with_robstab_on_the_paper_beam():
    """Two-mode design model of the paper's beam: no sample inside the certified margin is
    unstable, and the closest unstable sample lies beyond it."""
    model = sb.assemble(sb.paper_beam()).reduced(2)
    up = sb.uncertain_plant(model, BOX)
    K = filtered_velocity_feedback(model)[0]
    m = sb.robstab(up, K, omega=np.linspace(20.0, 45.0, 11))
    s = sb.sample_robustness(up, K, n=400, seed=3, box=1.5 * m.margin[1], margin=m)
    assert s.n_unstable > 0 and s.consistent and s.margin_violations == 0
    assert s.unstable_size >= m.margin[0]
    assert s.deltas[:8].tolist() == (1.5 * m.margin[1] * np.array(
        [[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)).tolist()
    inside = np.abs(s.deltas).max(axis=1) < m.margin[0]
    assert inside.any() and s.stable[inside].all()
    # within the stated box (margin > 0.7 here, so the box of half-width 1 is not safe)
    s1 = sb.sample_robustness(up, K, n=100, seed=4)
    assert s1.n_unstable == int((~s1.stable).sum()) and s1.box == 1.0
    # the margin as a number or a (lower, upper) pair gives the same cross-check
    for given in (m.margin[0], m.margin):
        s2 = sb.sample_robustness(up, K, n=100, seed=4, margin=given)
        assert s2.margin_violations == int(np.sum(~s1.stable & (np.abs(s1.deltas).max(
            axis=1) < m.margin[0])))
    # stability only (the closed-loop eigenvalues, no frequency-response factorization):
    # the same poles, the same verdicts; performance NaN where stable, inf where not
    s3 = sb.sample_robustness(up, K, n=100, seed=4, performance=False)
    np.testing.assert_allclose(s3.max_real, s1.max_real, rtol=1e-9, atol=1e-9)
    assert s3.stable.tolist() == s1.stable.tolist()
    assert np.isnan(s3.performance[s3.stable]).all() and np.isinf(
        s3.performance[~s3.stable]).all()
    with pytest.raises(ConfigError, match="margin"):
        sb.sample_robustness(up, K, n=16, margin=-1.0)
    with pytest.raises(ConfigError, match="nothing to sample"):
        sb.sample_robustness(sb.uncertain_plant(model, sb.ParametricUncertainty()), K, n=16)


def test_robstab_of_an_lft_system_with_blocks_matches_the_uncertain_plant():
    """MATLAB-style robstab(sys, blocks) on the closed loop gives the UncertainPlant's
    margin, and its destabilizing Delta puts a pole at the critical frequency."""
    from smartbeam.systems.lft import lft_arrays

    model = sb.assemble(sb.paper_beam()).reduced(2)
    up = sb.uncertain_plant(model, sb.ParametricUncertainty(stiffness=0.5, mass=0.2,
                                                            damping=0.3))
    K = 0.1 * np.eye(4)
    m = sb.robstab(up, K, omega=[5.0, 20.0, 100.0])
    N = lft_arrays(up, K)
    m2 = sb.robstab((N.A, N.B, N.C, N.D), up.blocks, omega=[5.0, 20.0, 100.0])
    assert m2.margin == m.margin
    assert m2.verification["verified"] is True
    assert set(m2.destabilizing) == {"block 0", "block 1", "block 2"}
    assert "block 2 = -2" in str(m2)
    with pytest.raises(sb.ConfigError, match="blocks"):
        sb.robstab((N.A, N.B, N.C, N.D), [sb.RealRepeated(40)])


def test_robstab_certify_gives_a_whole_axis_margin_no_larger_than_the_grid():
    model = sb.assemble(sb.paper_beam()).reduced(2)
    up = sb.uncertain_plant(model, sb.ParametricUncertainty(stiffness=0.5, mass=0.2,
                                                            damping=0.3))
    plain = sb.robstab(up, 0.1 * np.eye(4))
    m = sb.robstab(up, 0.1 * np.eye(4), certify=True)
    assert not plain.guaranteed and "certify=True" in plain.guarantee
    assert m.guaranteed, m.guarantee
    assert m.margin[0] == pytest.approx(min(plain.margin[0], 1 / m.certified_level), rel=1e-12)
    assert m.margin[0] <= m.margin[1] and m.margin[1] == plain.margin[1]


@pytest.mark.slow
def test_the_study_h2_loop_is_certified_on_the_whole_axis_at_1_05_times_its_peak():
    """The study's H2 loop (4 elements, the default box): the whole-axis cover by interval
    certificates completes at 1.05 x the sweep's peak (its centred scalings certify long
    enough intervals), so the whole-axis margin is the grid margin / 1.05. A barrier start
    that certified shorter intervals needed 1.1 x (whole-axis margin 2.877 instead of
    3.014)."""
    from smartbeam.study.run import _model_phase
    from smartbeam.study.spec import paper_study

    study = paper_study()
    model = _model_phase(study)[0]
    w, u = study.weights, study.uncertainty
    P = sb.plant(model, voltage_weight=w.voltage_weight, sensor_noise=w.sensor_noise)
    up = sb.uncertain_plant(model, u.for_plant(), combine=u.combine,
                            voltage_weight=w.voltage_weight, sensor_noise=w.sensor_noise)
    m = sb.robstab(up, sb.h2syn(P).K, certify=True)
    assert m.guaranteed, m.guarantee
    assert m.certified_level <= 1.05 * m.peak_upper * (1 + 1e-12), m.guarantee
    assert m.margin[0] == pytest.approx(1 / m.certified_level, rel=1e-12)


def test_api_inputs_found_by_a_new_user_review_are_config_errors():
    """sample_robustness(seed=-1) raised numpy's ValueError, robstab(up, "K") a float
    conversion error; simulate's controller_form="bogus" and time_limit=nan were accepted."""
    model = sb.assemble(sb.paper_beam()).reduced(1)
    up = sb.uncertain_plant(model, sb.ParametricUncertainty(stiffness=0.1))
    with pytest.raises(sb.ConfigError) as info:
        sb.sample_robustness(up, 0.1 * np.eye(4), n=4, seed=-1)
    assert info.value.field == "seed"
    for K in ("K", [["a"]]):
        with pytest.raises(sb.ConfigError) as info:
            sb.robstab(up, K)
        assert info.value.field == "controller"
    for kw, field in ((dict(controller_form="bogus"), "controller_form"),
                      (dict(time_limit=float("nan")), "time_limit"),
                      (dict(time_limit=-1.0), "time_limit")):
        with pytest.raises(sb.ConfigError) as info:
            sb.simulate(model, sb.Impulse(force=1.0), t_end=0.01, dt=1e-3, **kw)
        assert info.value.field == field

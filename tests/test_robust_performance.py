"""Robust performance: the paper's weight, the main loop theorem per frequency, weight forms."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

import smartbeam as sb
from smartbeam.beam.paper import paper_weight
from smartbeam.errors import ConfigError
from test_robstab import filtered_velocity_feedback

SMALL_BOX = sb.ParametricUncertainty(mass=0.1, damping=0.2, stiffness=0.1)


@pytest.fixture(scope="module")
def one_mode():
    model = sb.assemble(sb.paper_beam()).reduced(1)
    return model, sb.uncertain_plant(model, SMALL_BOX), filtered_velocity_feedback(model)[0]


def _sensitivity(P, K, w):
    """S = (I - G K)^-1 at the measured outputs, from the two frequency responses."""
    G = sb.freqresp(P, w)[P.nz:, P.nw:]
    Kw = sb.freqresp(K, w)
    return np.stack([np.linalg.inv(np.eye(P.ny) - G[..., k] @ Kw[..., k])
                     for k in range(len(w))], axis=-1)


def _smax(S):
    return np.linalg.svd(np.moveaxis(S, -1, 0), compute_uv=False)[:, 0]


def test_paper_weight_forces_a_nominal_peak_of_1000(one_mode):
    """Errata: rate sensors give G(0) = 0, so S(0) = I and ||w_p S|| >= |w_p(0)| = 1000
    for every stabilizing controller; on the band up to 10 rad/s the peak is ~|w_p(j1)|."""
    model, _, K = one_mode
    up = sb.uncertain_plant(model, sb.ParametricUncertainty(stiffness=0.1))
    r = sb.robust_performance(up, K, paper_weight(), omega=[1.0], band_rad_s=(0.5, 10.0))
    assert r.nominal_peak >= 1000 * (1 - 1e-9) and r.nominal_peak_frequency < 1e-3
    assert r.upper[0] == pytest.approx(1000, rel=1e-6) and r.peak_upper >= 1000
    assert r.nominal_performance is False and r.robust_performance is False
    wp = np.abs(sb.freqresp(paper_weight(), r.omega)[0, 0])
    assert_allclose(r.nominal, wp * _smax(_sensitivity(up.nominal, K, r.omega)), rtol=1e-9)
    assert r.band == (0.5, 10.0)
    assert r.band_peaks["nominal"] == pytest.approx(r.nominal[1], rel=1e-12)   # w = 1 rad/s
    assert 0.12 < r.band_peaks["nominal"] < 0.14
    assert any("design model" in n for n in r.notes)


@pytest.fixture(scope="module")
def small_box_rp(one_mode):
    _, up, K = one_mode
    return sb.robust_performance(up, K, 0.3, omega=[15.0, 20.8, 27.6, 35.0], refine=False)


def test_mu_bounds_every_sampled_weighted_sensitivity(one_mode, small_box_rp):
    """Main loop theorem at each frequency: mu_RP(N(jw)) <= b < 1 implies
    sigma_max(w_p S_Delta(jw)) < b for every Delta in the box. Checked on the vertices and 300
    random parameter sets, each rebuilt from the scaled matrices."""
    _, up, K = one_mode
    r = small_box_rp
    assert r.robust_performance is True and r.peak_upper < 1
    w = r.omega[1:]                      # 0 is trivial (S = I)
    rng = np.random.default_rng(11)
    verts = np.array(np.meshgrid(*[[-1.0, 1.0]] * 3)).reshape(3, -1).T
    worst = np.zeros(w.size)
    for d in np.vstack([verts, rng.uniform(-1, 1, (300, 3))]):
        worst = np.maximum(worst, 0.3 * _smax(_sensitivity(up.at(*d), K, w)))
    assert np.all(worst <= r.upper[1:] * (1 + 1e-9))


def test_bounds_are_ordered_and_dominate_nominal_performance(small_box_rp):
    r = small_box_rp
    assert np.all(r.lower <= r.upper * (1 + 1e-9))
    assert np.all(r.nominal <= r.upper * (1 + 1e-9))       # Delta = 0 is in the box
    assert np.all(r.upper <= r.sigma_max * (1 + 1e-6))
    assert r.nominal_peak <= r.peak_upper and r.sigma_peak >= r.peak_upper


def test_callable_weight_gives_the_same_curves(one_mode, small_box_rp):
    _, up, K = one_mode
    r = sb.robust_performance(up, K, lambda s: np.full(np.shape(s), 0.3), omega=[27.6])
    ref = small_box_rp
    # the grid, 0 and the frequency of the loop's destabilizing perturbation (27.58 rad/s)
    assert r.omega[0] == 0.0 and 27.6 in r.omega.tolist() and r.omega.size == 3
    assert set(r.omega.tolist()) <= set(ref.omega.tolist())
    k = np.searchsorted(ref.omega, r.omega)
    assert_allclose(r.nominal, ref.nominal[k], rtol=1e-12)
    assert_allclose(r.sigma_max, ref.sigma_max[k], rtol=1e-12)
    assert_allclose(r.upper, ref.upper[k], rtol=2e-3)
    assert_allclose(r.peak_upper, ref.peak_upper, rtol=2e-3)


def test_sampled_performance_matches_an_independent_evaluation(one_mode):
    _, up, K = one_mode
    w = np.geomspace(1.0, 300.0, 40)
    s = sb.sample_robustness(up, K, n=10, seed=5, weight=paper_weight(), omega=w)
    wp = np.abs(sb.freqresp(paper_weight(), w)[0, 0])
    for i in (0, 7, 9):
        d = s.deltas[i]
        ref = (wp * _smax(_sensitivity(up.at(*d), K, w))).max()
        assert s.performance[i] >= ref * (1 - 1e-9)       # its grid also has the pole freqs
        assert s.performance[i] <= ref * 1.5
    assert s.worst_performance["performance"] == s.performance.max()


def test_weight_errors(one_mode):
    _, up, K = one_mode
    with pytest.raises(ConfigError, match="SISO"):
        sb.robust_performance(up, K, ct.ss(-np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2))))
    with pytest.raises(ConfigError, match="stable"):
        sb.robust_performance(up, K, ct.tf([1.0], [1.0, -1.0]))
    with pytest.raises(ConfigError, match="band_rad_s"):
        sb.robust_performance(up, K, 0.3, band_rad_s=(10.0, 1.0))
    with pytest.raises(ConfigError, match="weight"):
        sb.robust_performance(up, K, "w_p")


def test_certify_covers_the_whole_axis_at_or_above_the_sweep_peak():
    import smartbeam as sb
    from smartbeam.beam.paper import paper_weight

    model = sb.assemble(sb.paper_beam()).reduced(2)
    up = sb.uncertain_plant(model, sb.ParametricUncertainty(stiffness=0.2, damping=0.3))
    wp = 0.5 * paper_weight() * (1.0 / 1000.0)
    r = sb.robust_performance(up, 5.0 * np.eye(4), wp, certify=True)
    plain = sb.robust_performance(up, 5.0 * np.eye(4), wp)
    assert not plain.guaranteed and "certify=True" in plain.guarantee
    assert r.peak_upper == plain.peak_upper          # the flag does not move the sweep
    assert r.guaranteed, r.guarantee
    assert r.peak_upper <= r.certified_level <= 4.0 * 1.01 * r.peak_upper


def test_certify_with_a_callable_weight_says_why_not():
    import smartbeam as sb

    model = sb.assemble(sb.paper_beam()).reduced(1)
    up = sb.uncertain_plant(model, sb.ParametricUncertainty(stiffness=0.2))
    r = sb.robust_performance(up, 5.0 * np.eye(4), lambda s: 0.5 + 0 * s, omega=[20.8],
                              certify=True)
    assert not r.guaranteed and "state-space" in r.guarantee

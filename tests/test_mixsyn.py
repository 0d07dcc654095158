"""Mixed-sensitivity design (sb.mixsyn) and the plant-forced sensitivity limit
(sb.best_sensitivity)."""

import time
import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

import smartbeam as sb
from smartbeam.errors import AssumptionError, ConfigError

control = pytest.importorskip("control")

from test_hinfsyn import mixed_sensitivity_sp_2_11  # noqa: E402


def sp_2_11():
    """S&P Example 2.11: G = 200/((10s + 1)(0.05s + 1)^2), W1 = (s/M + wB)/(s + wB A)."""
    G = control.tf2ss(control.tf(200, np.polymul([10, 1], np.polymul([0.05, 1], [0.05, 1]))))
    W1 = control.tf([1 / 1.5, 10], [1, 1e-4 * 10])
    return G, W1


def ev(sys, w):
    """sys(jw) as a 2-D complex array (direct evaluation, no smartbeam code)."""
    A, B, C, D = (np.atleast_2d(np.asarray(m, float)) for m in (sys.A, sys.B, sys.C, sys.D))
    if A.size == 0:
        return D.astype(complex)
    return C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B) + D


def direct_tzw(G, K, Ws, w):
    """[W1 S; W2 K S; W3 T](jw) from S = inv(I - G K) evaluated at jw (positive feedback)."""
    g, k = ev(G, w), ev(K, w)
    S = np.linalg.inv(np.eye(g.shape[0]) - g @ k)
    blocks = []
    for W, M in zip(Ws, (S, k @ S, np.eye(g.shape[0]) - S), strict=True):
        if W is not None:
            blocks.append(ev(W, w) @ M)
    return np.vstack(blocks)


def independent_loop(G, K, Ws):
    """[W1 S; W2 K S; W3 T] by python-control alone: its augw (negative-feedback plant
    [W1, -W1 G; 0, W2; 0, W3 G; I, -G]) closed with its lft and -K (see also
    stacked_loop)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)      # augw uses control.connect
        P = control.augw(G, *Ws)
    return P.lft(-K)


def stacked_loop(G, K, Ws):
    """[W1 S; W2 K S; W3 T] stacked from separate control.feedback loops over a common
    input (positive feedback): non-minimal, with repeated and uncontrollable poles."""
    one = control.ss([], [], [], [[1.0]])
    loops = (control.feedback(one, G * K, sign=+1), control.feedback(K, G, sign=+1),
             -control.feedback(G * K, one, sign=+1))          # T = I - S = -G K S
    blocks = [W * L for W, L in zip(Ws, loops, strict=True) if W is not None]
    return control.append(*blocks) * control.ss([], [], [], np.ones((len(blocks), 1)))


def dense_peak(G, K, Ws):
    """max over a dense log grid of sigma_max of direct_tzw."""
    ws = np.logspace(-4, 4, 4001)
    return max(np.linalg.norm(direct_tzw(G, K, Ws, w), 2) for w in ws)


def test_sp_2_11_gamma_matches_the_hand_built_plant():
    G, W1 = sp_2_11()
    r = sb.mixsyn(G, W1, 1.0, rtol=1e-5)
    ref = sb.hinfsyn(mixed_sensitivity_sp_2_11(), 1, 1, rtol=1e-5)   # S&P's negative feedback
    assert round(r.gamma, 2) == 1.37                                  # published gamma_opt
    assert_allclose(r.gamma, ref.gamma, rtol=2e-5)
    lo, hi = r.gamma_bracket
    assert lo <= ref.gamma * (1 + 1e-5) and ref.gamma_bracket[0] <= hi * (1 + 1e-5)
    # positive feedback: our K is minus the controller of the hand-built (y = w - G u) plant
    for w in (0.1, 3.0, 30.0):
        assert_allclose(ev(r.K, w), -ev(ref.K, w), rtol=1e-3)


def test_sp_2_11_closed_loop_is_the_weighted_sensitivities():
    G, W1 = sp_2_11()
    W2 = control.ss([], [], [], [[1.0]])
    r = sb.mixsyn(G, W1, 1.0)
    W1s = control.tf2ss(W1)
    # the certified closed loop (smartbeam's lft of the augmented plant) vs S = inv(I - G K)
    for w in (1e-3, 0.5, 7.0, 100.0):
        assert_allclose(ev(r.closed_loop, w), direct_tzw(G, r.K, (W1s, W2, None), w),
                        rtol=1e-8, atol=1e-10)
    # an independently assembled loop: stable, and its norm is `achieved`
    cl = independent_loop(G, r.K, (W1s, W2, None))
    assert np.max(np.linalg.eigvals(cl.A).real) < 0
    n, _ = sb.hinfnorm(cl)
    assert_allclose(n, r.achieved, rtol=1e-5)
    assert r.achieved <= r.gamma * (1 + r.rtol)
    # `achieved` is sigma_max at the level-set peak, a lower bound; the level-set test proves
    # the norm is at most achieved * (1 + min(1e-6, rtol / 10)) (hinfsyn's certificate), so
    # a dense grid lies below that (at its peak it exceeded achieved by 1.3e-9 on one CPU)
    certified = r.achieved * (1 + min(1e-6, r.rtol / 10))
    assert r.achieved * (1 - 1e-4) <= dense_peak(G, r.K, (W1s, W2, None)) <= certified


def test_augmented_plant_sign_convention_with_w3():
    G, W1 = sp_2_11()
    W3 = control.tf([1, 10], [0.01, 100])                  # proper high-pass on T
    r = sb.mixsyn(G, W1, 0.5, W3, backoff=1.05)
    Ws = (control.tf2ss(W1), control.ss([], [], [], [[0.5]]), control.tf2ss(W3))
    for w in (0.01, 2.0, 50.0, 1e3):
        assert_allclose(ev(r.closed_loop, w), direct_tzw(G, r.K, Ws, w), rtol=1e-8,
                        atol=1e-10)
    cl = independent_loop(G, r.K, Ws)
    assert np.max(np.linalg.eigvals(cl.A).real) < 0
    assert_allclose(sb.hinfnorm(cl)[0], r.achieved, rtol=1e-5)
    assert dense_peak(G, r.K, Ws) <= r.achieved * (1 + min(1e-6, r.rtol / 10))  # certified
    assert r.gamma == pytest.approx(1.05 * r.gamma_opt)


def test_stacked_non_minimal_loop_with_w3_has_the_achieved_norm():
    # the loop stacked from control.feedback copies has 26 states with repeated and
    # uncontrollable poles; sb.hinfnorm used to return 1.235680 at 14 rad/s on it (peak
    # 1.2359165 at 9.98 rad/s), an ill-conditioned level crossing computed off the axis
    G, W1 = sp_2_11()
    W3 = control.tf([1, 10], [0.01, 100])
    r = sb.mixsyn(G, W1, 0.5, W3, backoff=1.05)
    Ws = (control.tf2ss(W1), control.ss([], [], [], [[0.5]]), control.tf2ss(W3))
    cl = stacked_loop(G, r.K, Ws)
    assert cl.nstates == 26
    for w in (0.01, 2.0, 9.98, 1e3):
        assert_allclose(ev(cl, w), direct_tzw(G, r.K, Ws, w), rtol=1e-8, atol=1e-10)
    n, w = sb.hinfnorm(cl)
    assert_allclose(n, r.achieved, rtol=1e-6)
    assert_allclose(w, 9.98, rtol=2e-3)


def mimo_plant():
    A = np.array([[-1.0, 0.5, 0, 0], [-0.5, -1.0, 0, 0], [0, 0, -3.0, 1.0], [0, 0, 0, -5.0]])
    B = np.array([[1.0, 0], [0, 0.5], [1.0, 1.0], [0, 2.0]])
    C = np.array([[1.0, 0, 1.0, 0], [0, 1.0, 0, 1.0]])
    return control.ss(A, B, C, np.zeros((2, 2)))


def test_mimo_per_channel_list_weights():
    G = mimo_plant()
    W1 = [control.tf([1 / 2, 1], [1, 1e-3]), control.tf([1 / 2, 2], [1, 2e-3])]
    W2 = [0.1, 0.2]
    W3 = [control.tf([1, 1], [0.02, 20]), 0.05]
    r = sb.mixsyn(G, W1, W2, W3)
    assert r.closed_loop.noutputs == 6 and r.closed_loop.ninputs == 2
    assert r.K.ninputs == 2 and r.K.noutputs == 2
    diag = [control.ss([], [], [], np.diag(W2))]

    def d(ws):
        return control.append(*[control.tf2ss(w) if not np.isscalar(w) else
                                control.ss([], [], [], [[w]]) for w in ws])

    Ws = (d(W1), diag[0], d(W3))
    Ws_ct = (W1[0] * np.diag([1, 0]) + W1[1] * np.diag([0, 1]), diag[0],
             W3[0] * np.diag([1, 0]) + W3[1] * np.diag([0, 1]))
    for w in (0.01, 1.0, 30.0):
        # near gamma_opt K has large gains: round-off of inv(I - G K) is ~1e-7 of the peak
        assert_allclose(ev(r.closed_loop, w), direct_tzw(G, r.K, Ws, w), rtol=1e-6,
                        atol=1e-6 * r.achieved)
    cl = independent_loop(G, r.K, Ws_ct)
    assert np.max(np.linalg.eigvals(cl.A).real) < 0
    assert_allclose(sb.hinfnorm(cl)[0], r.achieved, rtol=1e-5)
    lo, hi = r.gamma_bracket
    assert lo < hi <= r.gamma * (1 + 1e-12) and hi / lo - 1 <= 2e-4
    # a static 2x2 matrix weight equal to the list gives the same design
    r2 = sb.mixsyn(G, W1, np.diag(W2), W3)
    assert_allclose(r2.gamma, r.gamma, rtol=2e-4)


@pytest.mark.parametrize("args, exc, words", [
    (lambda G, W1: (G, [W1, W1], 1.0), ConfigError, ["W1", "list of 2", "needs 1 entry"]),
    (lambda G, W1: (G, W1, np.eye(2)), ConfigError, ["W2", "1x1"]),
    (lambda G, W1: (G, W1, 1.0, control.tf(1, [1, 1, 1]) * np.eye(2)), ConfigError,
     ["W3", "2x2"]),
    (lambda G, W1: (G, control.tf(1, [1, -1]), 1.0), AssumptionError,
     ["W1", "not stable", "s = 1"]),
    (lambda G, W1: (G, control.tf(1, [1, 0]), 1.0), AssumptionError,
     ["W1", "integral action", "A = 1e-4"]),
    (lambda G, W1: (G, W1, 1.0, control.tf([1, 0], [1])), AssumptionError,
     ["W3", "improper", "proper approximation"]),
    (lambda G, W1: (G, W1), AssumptionError, ["W2", "strictly proper", "D12 = 0"]),
    (lambda G, W1: (G, W1, control.tf(1, [1, 1])), AssumptionError, ["W2(oo)", "singular"]),
    (lambda G, W1: (G, [W1], [1.0, 2.0]), ConfigError, ["W2", "list of 2", "needs 1 entry"]),
])
def test_bad_weights_give_named_errors_fast(args, exc, words):
    G, W1 = sp_2_11()
    t0 = time.perf_counter()
    with pytest.raises(exc) as info:
        sb.mixsyn(*args(G, W1))
    assert time.perf_counter() - t0 < 1.0
    msg = str(info.value)
    for w in words:
        assert w in msg, (w, msg)


def test_weight_with_pole_near_zero_is_allowed():
    # S&P's W1 with A = 1e-6: pole at -1e-5, stable
    G, _ = sp_2_11()
    r = sb.mixsyn(G, control.tf([1 / 1.5, 10], [1, 1e-5]), 1.0)
    assert 1.3 < r.gamma < 1.5


def beam_G():
    model = sb.assemble(sb.paper_beam(n_elements=4))
    P = sb.plant(model)
    s, nw, nz = P.sys, P.nw, P.nz
    return P, control.ss(s.A, s.B[:, nw:], s.C[nz:], s.D[nz:, nw:])


def test_paper_beam_eq_3_26_sensitivity_limit():
    from smartbeam.beam.paper import paper_weight

    P, G = beam_G()
    assert (G.ninputs, G.noutputs) == (P.nu, P.ny)
    wp = paper_weight()                     # (s^2 + 2s + 10) / (s^2 + 70s + 0.01)
    t0 = time.perf_counter()
    lim = sb.best_sensitivity(G, [wp] * P.ny, 1 / 500)
    assert time.perf_counter() - t0 < 30
    assert lim.analytic == pytest.approx(1000.0, rel=1e-9)
    assert lim.analytic_frequency == 0.0 and "G(0) = 0" in lim.reason
    assert lim.lower <= lim.achieved <= lim.design.gamma * (1 + lim.design.rtol)
    # the certified lower bound (a level proven infeasible) agrees with the analytic one;
    # neither can exceed the other by more than the bracket (K = 0 achieves |w_p(0)|)
    assert abs(lim.lower / lim.analytic - 1) <= 1e-3
    assert lim.lower <= lim.analytic * (1 + 1e-9)
    assert any("strictly proper" in r for r in lim.reasons)
    assert "SensitivityLimit" in repr(lim)


def test_analytic_bound_at_a_finite_axis_zero_and_none_without():
    # G = (s^2 + 4)/((s + 1)^3): G(j2) = 0, G(0) != 0, G(oo) = 0
    G = control.tf2ss(control.tf([1, 0, 4], [1, 3, 3, 1]))
    wp = control.tf([1, 5], [1, 1])
    lim = sb.best_sensitivity(G, wp, 0.1)
    expected = abs((2j + 5) / (2j + 1))
    assert lim.analytic == pytest.approx(expected, rel=1e-6)
    assert lim.analytic_frequency == pytest.approx(2.0, rel=1e-6)
    assert lim.lower <= lim.achieved and lim.lower >= expected * (1 - 1e-3)
    # a biproper plant with no axis zero: nothing forced
    G2 = control.tf2ss(control.tf([1, 2], [1, 1]))
    lim2 = sb.best_sensitivity(G2, wp, 0.1)
    assert lim2.analytic == 0.0 and np.isnan(lim2.analytic_frequency)


def test_siso_weight_applies_to_every_channel_and_tuple_is_abcd():
    G = mimo_plant()
    w1 = control.tf([1 / 2, 1], [1, 1e-3])
    r = sb.mixsyn(G, w1, 0.1)
    r_list = sb.mixsyn(G, [w1, w1], [0.1, 0.1])
    assert_allclose(r.gamma, r_list.gamma, rtol=2e-4)
    s = control.tf2ss(w1)
    r_tuple = sb.mixsyn(G, (s.A, s.B, s.C, s.D), 0.1)      # a tuple is (A, B, C, D)
    assert_allclose(r_tuple.gamma, r.gamma, rtol=2e-4)
    from smartbeam.synthesis.mixsyn import augmented_plant

    Pa = augmented_plant(G, w1, 0.1)
    assert (Pa.ninputs, Pa.noutputs, Pa.nstates) == (4, 6, G.nstates + 2)


def test_old_home_of_best_sensitivity_warns_and_serves_the_same_objects():
    import smartbeam.synthesis.mixsyn as old
    from smartbeam.synthesis import sensitivity_limit as new

    with pytest.deprecated_call(match="sensitivity_limit"):
        assert old.best_sensitivity is new.best_sensitivity
    with pytest.deprecated_call(match="sensitivity_limit"):
        assert old.SensitivityLimit is new.SensitivityLimit
    with pytest.raises(AttributeError):
        _ = old.no_such_name

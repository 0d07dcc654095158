"""Time simulation: exactness against closed forms and scipy/python-control, energy balance,
convergence to the continuous loop, saturation, reproducibility, the paper's four loads."""

from __future__ import annotations

import warnings

import control
import numpy as np
import pytest
import scipy.linalg as sla
import scipy.signal as sig
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

import smartbeam as sb
from smartbeam.beam.damping import rayleigh_coefficients
from smartbeam.simulation.loads import paper_loads
from smartbeam.simulation.simulate import SamplingWarning, default_dt


@pytest.fixture(scope="module")
def model():
    return sb.assemble(sb.paper_beam())


@pytest.fixture(scope="module")
def plant1(model):
    """Plant with 1 V sensor noise: its H2 controller is stable, poles below 1.6e4 rad/s."""
    return sb.plant(model, sensor_noise=1.0, voltage_weight=2e-6)


@pytest.fixture(scope="module")
def K2(plant1):
    return sb.h2syn(plant1).K


def _physical_realization(model, plant):
    """x = [q; q'] from M, D, K (Eq. 2.17), independent of the simulator's modal code."""
    M, D, K = (np.asarray(a) for a in (model.M, model.D, model.K))
    n = M.shape[0]
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ K, -Mi @ D]])
    Bu = np.vstack([np.zeros((n, model.n_patches)), Mi @ model.actuator_matrix])
    assert plant.measurement == "voltage"
    Cy = np.hstack([np.zeros((model.n_patches, n)),
                    model.spec.sensor_gain * model.sensor_charge_matrix])
    return A, Bu, Cy


def _q_history(model, r):
    """Free-DOF displacements from the recorded nodal w and theta."""
    q = np.zeros((r.time.size, model.n_dof))
    for i, (node, kind) in enumerate(model.dof_labels):
        q[:, i] = (r.displacement if kind == "w" else r.rotation)[:, node]
    return q


def test_free_decay_of_one_mode_matches_the_damped_oscillation(model):
    phi = model.mode_shapes(2)[:, 1]
    w = 2 * np.pi * model.natural_frequencies(2)
    alpha, beta = rayleigh_coefficients(0.01, 0.01, w[0], w[1])
    zeta = alpha / (2 * w[1]) + beta * w[1] / 2
    wd = w[1] * np.sqrt(1 - zeta**2)
    for dt in (1e-3, 0.031):           # 0.031 s is longer than the mode's period (48 ms)
        r = sb.simulate(model, None, t_end=1.0, dt=dt, x0=phi)
        t = r.time
        eta = np.exp(-zeta * w[1] * t) * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta**2)
                                          * np.sin(wd * t))
        tip = phi[model.dof_index(-1, "w")]
        assert_allclose(r.tip, tip * eta, rtol=0, atol=1e-6 * abs(tip))
        assert_allclose(r.rotation[:, 2], phi[model.dof_index(2, "theta")] * eta, rtol=0,
                        atol=1e-6 * np.abs(phi).max())
        assert np.all(r.displacement[:, 0] == 0) and np.all(r.rotation[:, 0] == 0)


def test_open_loop_equals_lsim_with_held_inputs(model):
    P = sb.plant(model)
    dt, load = 2e-3, sb.WhiteNoise(intensity=1.0, seed=7)
    r = sb.simulate(model, load, plant=P, t_end=1.0, dt=dt)
    n_t = r.time.size
    f = np.zeros((n_t, P.nw + P.nu))
    f[:-1, :P.n_disturbance] = load.samples(n_t - 1, P.n_disturbance)
    tip_row = P.regulated_nodes.index(model.tip_node)
    _, yout, _ = sig.lsim((P.sys.A, P.sys.B, P.sys.C, P.sys.D), f, r.time, interp=False)
    assert_allclose(r.tip, yout[:, tip_row], rtol=0, atol=1e-8 * np.abs(yout[:, tip_row]).max())
    y = yout[:, P.nz:]
    assert_allclose(r.sensor, y, rtol=0, atol=1e-8 * np.abs(y).max())


def _discrete_closed_loop(P, K, dt):
    """ZOH plant (scipy) and ZOH controller (scipy), closed by hand: outputs tip w and u."""
    nd = P.n_disturbance
    A, B, C = P.sys.A, P.sys.B, P.sys.C
    Bw, Bu, C2 = B[:, :nd], B[:, P.nw:], C[P.nz:]
    Ad, Bd, *_ = sig.cont2discrete((A, np.hstack([Bw, Bu]), C, 0 * C[:, :1]), dt, "zoh")
    Bdw, Bdu = Bd[:, :nd], Bd[:, nd:]
    AK, BK, CK, DK, _ = sig.cont2discrete((K.A, K.B, K.C, K.D), dt, "zoh")
    nk = AK.shape[0]
    Acl = np.block([[Ad + Bdu @ DK @ C2, Bdu @ CK], [BK @ C2, AK]])
    Bcl = np.vstack([Bdw, np.zeros((nk, nd))])
    tip = P.regulated_nodes.index(P.model.tip_node)
    Ccl = np.vstack([np.hstack([C[tip], np.zeros(nk)]), np.hstack([DK @ C2, CK])])
    return Acl, Bcl, Ccl, np.zeros((Ccl.shape[0], nd)), dt


@pytest.mark.parametrize("form", ["modal", "dense"])
def test_unsaturated_closed_loop_equals_dlsim(model, plant1, K2, form):
    dt, load = 1e-4, sb.Impulse(force=7.0)
    r = sb.simulate(model, load, controller=K2, plant=plant1, t_end=0.3, dt=dt,
                    voltage_limit=None, controller_form=form)
    w = np.zeros((r.time.size, plant1.n_disturbance))
    w[:, plant1.disturbance_nodes.index(model.tip_node)] = load.signal(r.time, dt)
    _, y, _ = sig.dlsim(_discrete_closed_loop(plant1, K2, dt), w)
    assert_allclose(r.tip, y[:, 0], rtol=0, atol=1e-8 * np.abs(y[:, 0]).max())
    assert_allclose(r.voltage, y[:, 1:], rtol=0, atol=1e-8 * np.abs(y[:, 1:]).max())
    assert r.peak("voltage").max() > 100      # the controller really acts


def test_sensor_noise_enters_the_measurement_as_in_the_discrete_loop(model, plant1, K2):
    dt, sigma = 1e-4, plant1.sensor_noise
    noise = sb.WhiteNoise(seed=3)
    r = sb.simulate(model, None, controller=K2, plant=plant1, t_end=0.1, dt=dt,
                    voltage_limit=None, sensor_noise=noise)
    n = sigma * noise.samples(r.time.size, plant1.ny)
    Acl, _, Ccl, _, _ = _discrete_closed_loop(plant1, K2, dt)
    AK, BK, CK, DK, _ = sig.cont2discrete((K2.A, K2.B, K2.C, K2.D), dt, "zoh")
    Bdu = sig.cont2discrete((plant1.sys.A, plant1.sys.B[:, plant1.nw:], plant1.sys.C,
                             0 * plant1.sys.C[:, :4]), dt, "zoh")[1]
    Bn = np.vstack([Bdu @ DK, BK])                   # y = C2 x + n feeds DK and BK
    Dn = np.vstack([np.zeros((1, plant1.ny)), DK])
    _, y, _ = sig.dlsim((Acl, Bn, Ccl, Dn, dt), n)
    assert_allclose(r.voltage, y[:, 1:], rtol=0, atol=1e-8 * np.abs(y[:, 1:]).max())
    assert_allclose(r.tip, y[:, 0], rtol=0, atol=1e-8 * np.abs(y[:, 0]).max())


def test_discrete_and_reordered_controllers_give_the_same_run(model, plant1, K2):
    dt = 1e-4
    kw = dict(plant=plant1, t_end=0.05, dt=dt, voltage_limit=200.0)
    ref = sb.simulate(model, sb.Impulse(), controller=K2, **kw)
    Kd = control.c2d(K2, dt, "zoh")
    assert_allclose(sb.simulate(model, sb.Impulse(), controller=Kd, **kw).tip, ref.tip,
                    rtol=1e-9, atol=1e-14)
    perm = [2, 0, 3, 1]
    Kp = control.ss(K2.A, K2.B[:, perm], K2.C[perm], K2.D[perm][:, perm],
                    inputs=[f"y[{i}]" for i in perm], outputs=[f"u[{i}]" for i in perm])
    assert_allclose(sb.simulate(model, sb.Impulse(), controller=Kp, **kw).voltage,
                    ref.voltage, rtol=1e-9, atol=1e-9)


def test_energy_balance_at_the_default_step(model, plant1, K2):
    load = sb.PeriodicImpulse(amplitude=1.0, period=0.4, duration=0.05)
    q0 = model.static_displacement(force={-1: 0.5})
    r = sb.simulate(model, load, controller=K2, plant=plant1, t_end=0.6, x0=q0,
                    fast_poles="residualize")
    assert r.dt == pytest.approx(default_dt(plant1))
    assert 0 < r.saturated_fraction < 1
    # work of the loads and the actuators, from the recorded motion: forces and voltages are
    # constant over each step, so the work of a step is force times displacement increment
    f = load.signal(r.time[:-1], r.dt)
    nodes = [n for n, k in model.dof_labels if k == "w"]
    w_load = np.sum(f * np.diff(r.displacement[:, nodes], axis=0).sum(axis=1))
    dq = np.diff(_q_history(model, r), axis=0)
    w_act = np.sum(r.voltage[:-1] * (dq @ model.actuator_matrix))
    work = w_load + w_act
    assert abs(w_act) > 0.05 * abs(w_load)
    assert r.energy[0] == pytest.approx(0.5 * q0 @ model.K @ q0, rel=1e-12)
    balance = r.energy[-1] - r.energy[0] + r.dissipated[-1] - work
    assert abs(balance) < 1e-3 * abs(work)


def test_converges_to_the_continuous_closed_loop_at_first_order(model, plant1, K2):
    A, Bu, Cy = _physical_realization(model, plant1)
    Acl = np.block([[A + Bu @ K2.D @ Cy, Bu @ K2.C], [K2.B @ Cy, K2.A]])
    q0 = model.static_displacement(force={-1: 1.0})
    T, h = 0.05, 1e-4
    E = sla.expm(Acl * h)
    x = np.concatenate([q0, np.zeros(model.n_dof + K2.nstates)])
    ref = [x[model.dof_index(-1, "w")]]
    for _ in range(round(T / h)):
        x = E @ x
        ref.append(x[model.dof_index(-1, "w")])
    ref = np.array(ref)
    errs = []
    for k in (2, 4, 8, 16, 32):
        r = sb.simulate(model, None, controller=K2, plant=plant1, t_end=T, dt=h / k, x0=q0,
                        voltage_limit=None)
        errs.append(np.abs(r.tip[::k] - ref).max() / np.abs(ref).max())
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    print("errors", np.array(errs), "rates", rates)
    # first order (the held measurement and voltage lag by dt/2 on average); the controller's
    # fastest pole (1.6e4 rad/s) makes dt <= 5e-5 s the asymptotic range
    assert errs[-1] < 2e-3
    assert np.all(rates > 0.85) and abs(rates[-1] - 1.0) < 0.05


def test_voltages_respect_the_limit_while_commands_exceed_it(model, plant1, K2):
    kw = dict(plant=plant1, t_end=0.2, dt=2e-5)
    r = sb.simulate(model, sb.Impulse(force=70.0), controller=K2, voltage_limit=500.0, **kw)
    assert np.abs(r.voltage).max() <= 500.0
    assert np.abs(r.voltage_command).max() > 1000.0
    clipped = np.abs(r.voltage_command) > 500.0
    assert r.saturated_fraction == pytest.approx(clipped.any(axis=1).mean())
    assert_allclose(r.saturated_fraction_per_patch, clipped.mean(axis=0))
    assert_allclose(r.voltage, np.clip(r.voltage_command, -500, 500))
    lin = sb.simulate(model, sb.Impulse(force=70.0), controller=K2, voltage_limit=None, **kw)
    assert lin.saturated_fraction == 0 and np.abs(lin.tip - r.tip).max() > 1e-3 * r.peak()


def test_white_noise_runs_are_reproducible_and_shared_between_controllers(model, plant1, K2):
    kw = dict(plant=plant1, t_end=0.2, dt=1e-4)
    a = sb.simulate(model, sb.WhiteNoise(seed=5), **kw)
    b = sb.simulate(model, sb.WhiteNoise(seed=5), **kw)
    c = sb.simulate(model, sb.WhiteNoise(seed=6), **kw)
    assert np.array_equal(a.tip, b.tip) and not np.allclose(a.tip, c.tip)
    runs = sb.simulate_many(model, sb.WhiteNoise(seed=5), {"none": None, "H2": K2}, **kw)
    assert np.array_equal(runs["none"].tip, a.tip)
    assert runs["H2"].dt == runs["none"].dt and runs["H2"].rms() < a.rms()


def test_paper_beam_four_loads_tip_rms_reduction(model, plant1, K2):
    expected = {"impulse": 7.0, "sinusoid": 20.0, "periodic_impulse": 2.0, "white_noise": 5.0}
    factors = {}
    for name, load in paper_loads(model).items():
        runs = sb.simulate_many(model, load, {"none": None, "H2": K2}, plant=plant1, t_end=2.0,
                                fast_poles="residualize")
        factors[name] = runs["none"].rms("tip") / runs["H2"].rms("tip")
        assert np.abs(runs["H2"].voltage).max() <= 500.0
    print("tip RMS reduction factors (H2, sensor_noise = 1 V):", factors)
    for name, f in expected.items():
        assert factors[name] > f, name


def test_default_dt_follows_design_modes_and_controller_poles(model, plant1, K2):
    f_top = model.natural_frequencies(model.n_coords)[-1]
    assert default_dt(plant1) == pytest.approx(1 / (20 * f_top))
    fast = np.abs(np.linalg.eigvals(K2.A)).max()
    assert default_dt(plant1, [K2]) == pytest.approx(2 * np.pi / (20 * fast))
    with pytest.warns(SamplingWarning, match="Nyquist"):
        slow = sb.simulate(model, None, controller=K2, plant=plant1, t_end=0.01, dt=1e-3)
    # the result says it too (the study's report reads it from there)
    assert f"{fast:.4g} rad/s" in slow.sampling_note and "Nyquist" in slow.sampling_note
    assert "sampling_note" in repr(slow)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = sb.simulate(model, None, controller=K2, plant=plant1, t_end=2e-3)
    assert r.dt == pytest.approx(2 * np.pi / (20 * fast))
    assert r.sampling_note == "" and "sampling_note" not in repr(r)
    res = sb.simulate(model, None, controller=K2, plant=plant1, t_end=0.01, dt=1e-3,
                      fast_poles="residualize")
    assert res.sampling_note == ""          # the fast modes were replaced by their DC gain


def test_residualized_fast_poles_track_the_full_controller(model, plant1, K2):
    kw = dict(plant=plant1, t_end=0.3, voltage_limit=None)
    full = sb.simulate(model, sb.Impulse(), controller=K2, dt=1e-5, **kw)
    res = sb.simulate(model, sb.Impulse(), controller=K2, dt=5e-5, fast_poles="residualize",
                      **kw)
    assert np.abs(full.tip[::5] - res.tip).max() < 0.02 * full.peak()


def test_unstable_sampled_loop_is_reported(model):
    with pytest.warns(UserWarning, match="diverged"):
        r = sb.simulate(model, sb.Impulse(), controller=1000 * np.eye(4), t_end=0.5, dt=5e-5,
                        voltage_limit=None, check_stability=True)
    assert r.stable is False and r.spectral_radius > 1 and r.diverged_at < 0.5
    assert np.isnan(r.tip[-1])


@pytest.mark.parametrize("kwargs", [
    dict(dt=-1e-3), dict(dt=0.0), dict(dt=float("nan")), dict(t_end=1e-4, dt=1e-3),
    dict(t_end=-1.0), dict(voltage_limit=float("nan")), dict(voltage_limit=-5.0),
    dict(x0=np.full(8, np.nan)), dict(x0=np.zeros(5)), dict(load=sb.Impulse(node=9)),
    dict(load=sb.Impulse(node=0)), dict(load=sb.Sinusoid(1.0, 3.0, nodes=[1, 7])),
    dict(load=np.full(11, np.nan)), dict(load=np.ones(3)), dict(load="wind"),
    dict(controller=np.full((4, 4), np.nan)), dict(controller=np.eye(3)),
    dict(controller=control.ss(-np.eye(2), np.ones((2, 4)), np.ones((4, 2)), 0)),
    dict(plant="P"), dict(fast_poles="drop"),
])
def test_bad_input_is_a_config_error(model, kwargs):
    args = dict(load=sb.Impulse(), t_end=0.01, dt=1e-3) | kwargs
    with pytest.raises(sb.ConfigError):
        sb.simulate(model, **args)


def test_peak_and_rms_reject_unknown_histories(model):
    r = sb.simulate(model, sb.Impulse(), t_end=0.01, dt=1e-3)
    assert r.peak("displacement").shape == (model.n_nodes,)
    assert r.rms("voltage").shape == (4,)
    with pytest.raises(sb.ConfigError):
        r.peak("speed")
    with pytest.raises(ValueError):
        r.tip[0] = 1.0


def test_loops_above_the_modal_size_limit_are_stepped(model, plant1, K2, monkeypatch):
    """The modal path is taken by size only: above MODAL_MAX_STATES every chunk is stepped
    (stepping is O(nnz) per sample, the modal path O(N^2))."""
    from smartbeam.simulation import _engine

    kw = dict(controller=K2, plant=plant1, t_end=0.05, dt=1e-4, voltage_limit=500.0)
    calls = []
    linear_chunk = _engine._linear_chunk
    monkeypatch.setattr(_engine, "_linear_chunk", lambda *a: calls.append(1) or linear_chunk(*a))
    fast = sb.simulate(model, sb.Impulse(force=1.0), **kw)
    assert calls                      # this loop is within the limit: modal chunks
    calls.clear()
    monkeypatch.setattr(_engine, "MODAL_MAX_STATES", 4)
    slow = sb.simulate(model, sb.Impulse(force=1.0), **kw)
    assert not calls
    assert_allclose(fast.tip, slow.tip, rtol=0, atol=1e-9 * np.abs(slow.tip).max())


@pytest.mark.parametrize("force", [1.0, 70.0])        # unsaturated; saturated (chunk stepped)
def test_modal_chunks_agree_with_stepping(model, plant1, K2, monkeypatch, force):
    """The modal fast path of the unsaturated loop against the plain step-by-step loop, over
    several chunks, with a load and sensor noise; to round-off times the condition number of
    the closed loop's eigenvectors, accumulated over the steps."""
    from smartbeam.simulation import _engine

    kw = dict(controller=K2, plant=plant1, t_end=0.5, dt=1e-4, voltage_limit=500.0,
              sensor_noise=sb.WhiteNoise(seed=2))
    calls = {"modal": 0, "conds": []}
    modal_form, linear_chunk = _engine.modal_form, _engine._linear_chunk

    def spy_form(d):
        mf = modal_form(d)
        calls["conds"].append(np.linalg.cond(mf.V) if mf is not None else np.inf)
        return mf

    def spy_chunk(*a):
        ok = linear_chunk(*a)
        calls["modal"] += ok
        return ok

    monkeypatch.setattr(_engine, "modal_form", spy_form)
    monkeypatch.setattr(_engine, "_linear_chunk", spy_chunk)
    fast = sb.simulate(model, sb.Impulse(force=force), **kw)
    assert len(calls["conds"]) == 1 and np.isfinite(calls["conds"][0])   # modal form taken
    # each step rounds once per mode, amplified by cond(V); the errors of both paths
    # accumulate over the run at most linearly in its number of steps
    tol = calls["conds"][0] * np.finfo(float).eps * fast.time.size
    assert tol < 1e-9
    monkeypatch.setattr(_engine, "MODAL", False)
    slow = sb.simulate(model, sb.Impulse(force=force), **kw)
    n_chunks = -(-fast.time.size // _engine.CHUNK)
    assert n_chunks >= 3
    # the chunks whose commands saturate are stepped, the quiet ones are modal
    cmd = np.asarray(fast.voltage_command).reshape(fast.time.size, -1)
    saturated = np.flatnonzero((np.abs(cmd) > 500.0).any(axis=1))
    stepped = np.unique(saturated // _engine.CHUNK).size
    assert (stepped > 0) == (force == 70.0)
    assert calls["modal"] == n_chunks - stepped
    assert (force == 70.0) == (fast.saturated_fraction > 0)
    for name in ("tip", "voltage", "voltage_command"):
        a, b = getattr(fast, name), getattr(slow, name)
        assert_allclose(a, b, rtol=0, atol=tol * np.abs(b).max())


def test_modal_path_declines_an_unstable_or_defective_loop(monkeypatch):
    from types import SimpleNamespace

    from smartbeam.simulation import _engine

    d = SimpleNamespace(N=2, ny=1, nu=1)          # what modal_form reads before A_cl
    for Acl in ([[1.01, 0.0], [0.0, 0.5]],        # unstable sampled loop
                [[0.5, 1.0], [0.0, 0.5]]):        # defective: no eigenvector basis
        monkeypatch.setattr(_engine, "closed_loop_matrix", lambda _, A=Acl: np.array(A))
        assert _engine.modal_form(d) is None


@settings(max_examples=30, deadline=None)
@given(m=st.integers(1, 6), n=st.integers(0, 300), seed=st.integers(0, 10**6))
def test_first_order_scan_equals_the_sequential_recursion(m, n, seed):
    """The doubling scan of the modal path against w_k = lam w_{k-1} + g_k step by step (and
    scipy.signal.lfilter), for stable eigenvalues: each value is a sum of at most 32 terms
    within its block plus a carry from log2(n) passes, so the error is a few ulps of
    (32 + log2 n) times the sum of the terms' sizes."""
    from smartbeam.simulation._engine import first_order_scan

    rng = np.random.default_rng(seed)
    lam = rng.uniform(0.0, 0.999, m) * np.exp(1j * rng.uniform(-np.pi, np.pi, m))
    g = rng.standard_normal((m, n)) + 1j * rng.standard_normal((m, n))
    w0 = rng.standard_normal(m) + 1j * rng.standard_normal(m)
    W = first_order_scan(lam, g, w0)
    ref = np.empty_like(g)
    w = w0.copy()
    for k in range(n):
        w = lam * w + g[:, k]
        ref[:, k] = w
    size = np.abs(g).sum(axis=1, keepdims=True) + np.abs(w0)[:, None]   # bounds every sum
    tol = 4 * (min(n, 32) + np.log2(n + 2)) * np.finfo(float).eps * size
    assert np.all(np.abs(W - ref) <= tol)
    for i in range(m):
        if n:
            y = sig.lfilter([1.0], [1.0, -lam[i]], g[i], zi=[lam[i] * w0[i]])[0]
            assert np.all(np.abs(y - ref[i]) <= 8 * np.finfo(float).eps * n * size[i])

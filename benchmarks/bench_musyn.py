"""mu-synthesis benchmark (issue #15): the S&P distillation column against dkpy, and the
paper beam's worst-case gains.

Run:  OPENBLAS_NUM_THREADS=1 python benchmarks/bench_musyn.py [--dkpy PYTHON] [--big-box]
      [--repeat 3] [--distillation-only]

1. Skogestad & Postlethwaite (2005) Table 8.1 (``smartbeam.design.examples.distillation``:
   G = 1/(75s+1) [[87.8, -86.4], [108.2, -109.6]], diagonal complex input uncertainty
   w_I = (s+0.2)/(0.5s+1), w_P = 0.5(10s+1)/(10s+1e-5), the integrator moved to -1e-6 rad/s
   as dkpy does). sb.musyn (default options) against dkpy 0.1.9's documented example
   (DkIterFixedOrder, 3 iterations, 4th-order D fits, 61 frequencies, SLICOT synthesis, LMI
   bisection for mu) run in a subprocess with a timeout (``--dkpy`` or
   ``$SMARTBEAM_DKPY_PYTHON``: the interpreter of a separate venv made with
   ``python -m venv venv-dkpy && venv-dkpy/bin/pip install dkpy cvxpy control slycot``;
   without one the peer is skipped; "dnf"/"failed" is a result). dkpy's controller is re-analysed by
   sb.musynperf, so both mu columns come from the same certified analysis.
2. The paper beam (4 elements, study defaults: voltage_weight 1e-5, sensor_noise 1, H-inf
   back-off 1.05, box +-10/30/10 %; ``--big-box`` adds +-20/50/30 %): sb.wcgain of the
   study's H-infinity controller and of sb.musyn(up, level=L) controllers, as multiples of
   gamma_opt (the nominal H-infinity optimum of the same w -> z channels; no controller can
   go below 1 since the nominal plant is in the box). "gap closed" is
   1 - (wc_mu - gamma_opt) / (wc_Hinf - gamma_opt), on the certified upper bounds.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import smartbeam as sb  # noqa: E402
from smartbeam.design.examples import distillation  # noqa: E402
from smartbeam.systems.lft import lft_arrays  # noqa: E402

_PEER = """
import sys, time, warnings, numpy as np
warnings.filterwarnings("ignore")
import dkpy
eg = dkpy.example_skogestad2006_p325()
dk = dkpy.DkIterFixedOrder(controller_synthesis=dkpy.HinfSynSlicot(),
                           structured_singular_value=dkpy.SsvLmiBisection(),
                           d_scale_fit=dkpy.DScaleFitSlicot(), n_iterations=3, fit_order=4)
blocks = [dkpy.ComplexFullBlock(1, 1), dkpy.ComplexFullBlock(1, 1),
          dkpy.ComplexFullBlock(2, 2)]
t = time.perf_counter()
K, N, mu, info, _ = dk.synthesize(eg["P"], eg["n_y"], eg["n_u"], np.logspace(-3, 3, 61),
                                  blocks)
el = time.perf_counter() - t
np.savez(sys.argv[1], A=K.A, B=K.B, C=K.C, D=K.D, mu=mu, elapsed=el,
         mus=np.array([float(np.max(i.mu_omega)) for i in info]))
"""


def _dkpy(python: str, timeout: float):
    with tempfile.TemporaryDirectory(prefix="musyn_bench_") as d:
        out = os.path.join(d, "k.npz")
        script = os.path.join(d, "peer.py")
        with open(script, "w") as f:
            f.write(_PEER)
        try:
            p = subprocess.run([python, script, out], capture_output=True, text=True,
                               timeout=timeout)
        except subprocess.TimeoutExpired:
            return f"dnf (> {timeout:.0f} s)"
        except OSError as e:
            return f"failed ({e})"
        if p.returncode != 0 or not os.path.exists(out):
            last = (p.stderr.strip().splitlines() or ["?"])[-1]
            return f"failed: {last[:120]}"
        z = np.load(out)
        return {k: z[k] for k in z.files}


def _dense_mu(N, blocks):
    """Peak mu upper bound of a closed loop by a dense LU solve per frequency (no
    factorization shared across frequencies): (whole grid, 1e-3..1e3 band, peak frequency)."""
    w = np.r_[0.0, np.logspace(-7, 3, 500)]
    n = N.A.shape[0]
    ups = np.array([sb.mussv(N.C @ np.linalg.solve(1j * x * np.eye(n) - N.A, N.B) + N.D,
                             blocks, lower=False).upper for x in w])
    band = (w >= 1e-3) & (w <= 1e3)
    i = int(np.argmax(ups))
    return float(ups[i]), float(ups[band].max()), float(w[i])


def distillation_rows(python: str | None, timeout: float, repeat: int = 3):
    P, blocks, ny, nu = distillation()
    musyn = sb.musyn           # imports outside the timing, as for dkpy's (its snippet times
    t = time.perf_counter()    # dk.synthesize only)
    r = musyn(P, blocks, nmeas=ny, ncon=nu)
    first = time.perf_counter() - t
    times = [first]

    def more(n):
        for _ in range(n):
            t = time.perf_counter()
            musyn(P, blocks, nmeas=ny, ncon=nu)
            times.append(time.perf_counter() - t)

    more(repeat - 1)
    # the peer runs between two halves of our calls, so that a drift of the machine's speed
    # during the run affects both sides alike
    peer = _dkpy(python, timeout) if python else None
    more(repeat)
    ours = float(np.median(times))
    print(f"sb.musyn: first call {first:.2f} s (one-time costs after the imports), median of "
          f"{len(times)} calls {ours:.2f} s (half before dkpy's run, half after): "
          f"{[round(x, 2) for x in times]}")
    print("S&P Table 8.1 distillation, sb.musyn per iteration (certified, unscaled loop):")
    for i in r.iterations:
        print(f"  it {i.index}: mu [{i.mu_lower:.4f}, {i.mu_upper:.4f}]  K-step gamma "
              f"{i.gamma:.4f}  D orders {list(i.fit_orders)}  {i.elapsed:.2f} s")
    print(f"  final (full certified sweep): mu in [{r.mu_lower:.4f}, {r.mu_upper:.4f}], "
          f"controller order {r.iterations[r.best_iteration].controller_order}, "
          f"stop: {r.stop_reason}")
    rows = [("sb.musyn", f"{r.mu_upper:.4f}", f"{r.mu_lower:.4f}",
             str(r.iterations[r.best_iteration].controller_order), f"{ours:.1f}")]
    if python:
        if isinstance(peer, str):
            rows.append(("dkpy 0.1.9", peer, "", "", ""))
        else:
            K = (peer["A"], peer["B"], peer["C"], peer["D"])
            N = lft_arrays(P, K, nu=nu, ny=ny)
            whole, band, wpk = _dense_mu(N, blocks)
            print(f"  dkpy per iteration (its own LMI mu on its 61 points): "
                  f"{np.round(peer['mus'], 4).tolist()}, final {float(peer['mu']):.4f}")
            print(f"  dkpy's controller re-analysed (dense LU solves: its state matrix has "
                  f"condition ~1e17, too ill-conditioned for sb.freqresp): mu upper "
                  f"{whole:.4f} on 0 and 1e-7..1e3 rad/s (peak at {wpk:.3g} rad/s), "
                  f"{band:.4f} on its band 1e-3..1e3")
            rows.append(("dkpy 0.1.9", f"{whole:.4f}", "", str(peer["A"].shape[0]),
                         f"{float(peer['elapsed']):.1f}"))
            print(f"  time ratio dkpy / sb.musyn: {float(peer['elapsed']) / ours:.1f}x "
                  f"(median), {float(peer['elapsed']) / first:.1f}x (sb.musyn's first call)")
            rows.append(("  on 1e-3..1e3", f"{band:.4f}", "", "", ""))
    print(f"\n  {'design':12s} {'mu upper':>9s} {'mu lower':>9s} {'order':>6s} {'time s':>7s}")
    for row in rows:
        print(f"  {row[0]:12s} {row[1]:>9s} {row[2]:>9s} {row[3]:>6s} {row[4]:>7s}")


def _beam(box):
    from smartbeam.beam.assembly import assemble
    from smartbeam.study.spec import paper_study
    from smartbeam.systems.plant import plant as make_plant
    from smartbeam.systems.uncertain import ParametricUncertainty, uncertain_plant

    st = paper_study()
    model = assemble(st.beam)
    w = st.weights
    kw = dict(voltage_weight=w.voltage_weight, sensor_noise=w.sensor_noise)
    P = make_plant(model, **kw)
    up = uncertain_plant(model, ParametricUncertainty(*box), **kw)
    h = sb.hinfsyn(P.sys, nmeas=P.ny, ncon=P.nu, rtol=st.hinf.rtol, backoff=st.hinf.backoff)
    return up, h


def _vertex_floor(up):
    """max over the box's vertices of the vertex plant's own H-infinity optimum: a lower
    bound on every controller's worst-case gain."""
    import itertools

    best, at = 0.0, None
    for d in itertools.product((-1.0, 1.0), repeat=3):
        gp = up.at(*d)
        g = sb.hinfsyn(gp.sys, nmeas=gp.ny, ncon=gp.nu, rtol=1e-4).gamma_bracket[0]
        if g > best:
            best, at = g, d
    return best, at


def beam_rows(box, levels, order):
    up, h = _beam(box)
    g0 = h.gamma_opt
    t = time.perf_counter()
    wh = sb.wcgain(up, h.K)
    th = time.perf_counter() - t
    pct = "/".join(f"{100 * x:g}" for x in box)
    print(f"\nPaper beam, box +-{pct} % (mass/damping/stiffness), gamma_opt = {g0:.6g}")
    floor, at = _vertex_floor(up)
    print(f"  floor: no controller's worst-case gain is below {floor / g0:.4f} gamma_opt "
          f"(the H-inf optimum of the vertex plant delta = {at}, its own best controller)")
    print(f"  best possible 'gap closed' against the Hinf row: "
          f"{1 - (floor - g0) / (wh.upper - g0):.2f}")
    print(f"  {'controller':22s} {'wc lower':>9s} {'wc upper':>9s} {'gap closed':>10s} "
          f"{'order':>6s} {'design s':>9s} {'wcgain s':>9s}")
    print(f"  {'Hinf (backoff 1.05)':22s} {wh.lower / g0:9.4f} {wh.upper / g0:9.4f} "
          f"{'':>10s} {h.X.shape[0]:6d} {'':>9s} {th:9.1f}")
    for L in levels:
        t = time.perf_counter()
        r = sb.musyn(up, level=L * g0, max_iter=8, order=order)
        td = time.perf_counter() - t
        t = time.perf_counter()
        wm = sb.wcgain(up, r.K)
        tw = time.perf_counter() - t
        closed = 1 - (wm.upper - g0) / (wh.upper - g0)
        n_k = r.iterations[r.best_iteration].controller_order
        print(f"  {f'musyn level {L:g} g_opt':22s} {wm.lower / g0:9.4f} {wm.upper / g0:9.4f} "
              f"{closed:10.2f} {n_k:6d} {td:9.1f} {tw:9.1f}   (mu {r.mu_upper:.4f}, "
              f"real-as-complex {r.complex_mu_upper:.4f})")
        if r.reduced is not None and r.reduced.stable:
            wr = sb.wcgain(up, r.reduced.K)
            print(f"  {f'  reduced to {r.reduced.order}':22s} {wr.lower / g0:9.4f} "
                  f"{wr.upper / g0:9.4f} {1 - (wr.upper - g0) / (wh.upper - g0):10.2f} "
                  f"{r.reduced.order:6d}   (mu {r.reduced.mu_upper:.4f}, re-certified)")
        elif r.reduced is not None:
            print(f"  reduced to {r.reduced.order}: does not stabilize the nominal plant")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dkpy", default=os.environ.get("SMARTBEAM_DKPY_PYTHON", ""),
                    help="python of a separate venv with dkpy and cvxpy (default: "
                         "$SMARTBEAM_DKPY_PYTHON; empty: skip the peer)")
    ap.add_argument("--timeout", type=float, default=300.0)
    ap.add_argument("--repeat", type=int, default=3, help="sb.musyn calls on the distillation")
    ap.add_argument("--distillation-only", action="store_true")
    ap.add_argument("--big-box", action="store_true")
    ap.add_argument("--levels", type=float, nargs="*", default=[1.05, 1.2])
    ap.add_argument("--order", type=int, default=40, help="reduced musyn controller order")
    a = ap.parse_args()
    distillation_rows(a.dkpy or None, a.timeout, a.repeat)
    if a.distillation_only:
        return
    beam_rows((0.1, 0.3, 0.1), a.levels, a.order)
    if a.big_box:
        beam_rows((0.2, 0.5, 0.3), a.levels, a.order)


if __name__ == "__main__":
    sys.exit(main())

"""Benchmark: mussv on the paper's robust-performance structure vs slycot.ab13md.

Matrices: the closed loop of the paper beam (n elements) with the paper's uncertainty
(mass 10 %, damping 30 %, stiffness 10 %) and an H2 controller, weighted by the paper's
performance weight: N(jw) is (3 n_dof + 4) square, structure three RealRepeated(n_dof) plus
ComplexFull(4, 4). Per frequency (warm-started chain over a log grid, as in a sweep) we time
``mussv(..., lower=False)`` (upper), ``upper=False`` (lower) and both; ab13md gets the same
matrices with the repeated blocks split into independent real scalars, in a subprocess under a
timeout. Also the whole robust-performance sweep (``sb.robust_performance``) of the 4-element
model. Usage: OPENBLAS_NUM_THREADS=1 python benchmarks/bench_mu.py [--elements 4 10 25]
[--grid 500] [--nfreq 500 50 10] [--ab13md-freqs 3] [--timeout 120] [--lower-only]

``--corpus N``: instead, the lower-bound corpus of ``tests/mu_corpus.py`` (the first N
problems; 2x2 with two real scalars or a real and a complex one, rank-one mixed, each with
exact mu computed independently): per kind the fraction of lower bounds >= 0.99 mu, the
smallest lower/mu, upper/mu, the time per matrix and the mu = 0 cases settled (upper 0) with
their time; ab13md (upper bound only, repeated real blocks split) side by side if slycot is
importable.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
import time
from pathlib import Path

import numpy as np

import smartbeam as sb
from smartbeam.beam.paper import paper_weight
from smartbeam.robust.performance import _sensitivity_plant, _weight, _weighted
from smartbeam.systems._ss import as_arrays
from smartbeam.systems.freqresp import freqresp

UNC = dict(mass=0.1, damping=0.3, stiffness=0.1)


def rp_system(n_el: int):
    model = sb.assemble(sb.paper_beam(n_elements=n_el))
    up = sb.uncertain_plant(model, sb.ParametricUncertainty(**UNC))
    K = as_arrays(sb.h2syn(sb.plant(model)).K)
    N0 = sb.lft(_sensitivity_plant(up), (K.A, K.B, K.C, K.D), nu=up.nu, ny=up.ny)
    sysw = _weighted(as_arrays(N0), up.n_delta, up.ny, _weight(paper_weight())[1])
    return up, sysw, [*up.blocks, sb.ComplexFull(up.ny, up.ny)]


def _ab13md_worker(mats, nblock, itype, q):
    from slycot import ab13md
    out = []
    for M in mats:
        t = time.perf_counter()
        mu = ab13md(M, nblock, itype)[0]
        out.append((time.perf_counter() - t, float(mu)))
    q.put(out)


def run_ab13md(mats, nreal, timeout):
    nblock = np.array([1] * nreal + [4])
    itype = np.array([1] * nreal + [2])
    q = mp.Queue()
    p = mp.Process(target=_ab13md_worker, args=(mats, nblock, itype, q))
    p.start()
    p.join(timeout)
    if p.is_alive():
        p.terminate()
        p.join()
        return None
    return q.get()


def bench(n_el, nfreq, nab, timeout, grid=500):
    """Warm-started chain over ``nfreq`` evenly spaced points of a ``grid``-point log grid
    (10..1e4 rad/s): with nfreq == grid, the per-frequency cost of a 500-point sweep."""
    up, sysw, blocks = rp_system(n_el)
    nreal = sum(b.n for b in up.blocks)
    w = np.logspace(1, 4, grid)[np.linspace(0, grid - 1, nfreq).round().astype(int)]
    G = freqresp(sysw, w)
    res = {}
    for mode, kw in (("upper", {"lower": False}), ("lower", {"upper": False}), ("both", {})):
        prev, ts, vals = None, [], []
        for k in range(nfreq):
            t = time.perf_counter()
            prev = sb.mussv(G[:, :, k], blocks, warm_start=prev, **kw)
            ts.append(time.perf_counter() - t)
            vals.append((prev.lower, prev.upper))
        res[mode] = (float(np.median(ts)), np.array(vals))
    idx = np.linspace(0, nfreq - 1, nab).astype(int)
    ab = run_ab13md([G[:, :, k] for k in idx], nreal, timeout)
    return G.shape[0], res, idx, ab


def bench_lower(n_el, nfreq):
    """lower_bound on the normalized matrices of a warm-started chain: SLSQP only (old) vs
    power iteration + one SLSQP polish (new). Returns medians (s) and new/old lower ratios."""
    from smartbeam.robust._mu_lower import lower_bound
    from smartbeam.systems.blocks import as_structure
    _, sysw, blocks = rp_system(n_el)
    s = as_structure(blocks)
    G = freqresp(sysw, np.logspace(1, 4, nfreq))
    out = {}
    for name, kw in (("old", {"power": False}), ("new", {})):
        prev, ts, vals = None, [], []
        for k in range(nfreq):
            M = G[:, :, k] / np.linalg.norm(G[:, :, k], 2)
            t = time.perf_counter()
            lo, d = lower_bound(M, s, warm=prev, **kw)
            ts.append(time.perf_counter() - t)
            prev = d if d is not None else prev
            vals.append(lo)
        out[name] = (float(np.median(ts)), np.array(vals))
    return out["old"][0], out["new"][0], out["new"][1] / out["old"][1]


def _ab13md_corpus_worker(problems, q):
    try:
        from slycot import ab13md
    except ImportError:
        q.put(None)
        return
    out = []
    for M, nblock, itype in problems:
        t = time.perf_counter()
        mu = ab13md(np.asarray(M, dtype=complex), np.array(nblock), np.array(itype))[0]
        out.append((time.perf_counter() - t, float(mu)))
    q.put(out)


def _ab13md_structure(blocks):
    nb, it = [], []
    for b in blocks:
        if isinstance(b, sb.RealRepeated):
            nb += [1] * b.n
            it += [1] * b.n
        elif isinstance(b, sb.ComplexRepeated):
            nb.append(1)          # only n = 1 in the corpus (ab13md has no repeated block)
            it.append(2)
        else:
            nb.append(b.rows)
            it.append(2)
    return nb, it


def bench_corpus(n, timeout):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from mu_corpus import corpus

    probs = corpus(n)
    rows = []
    for kind, M, blocks, exact in probs:
        t = time.perf_counter()
        b = sb.mussv(M, blocks)
        rows.append((kind, exact, b.lower, b.upper, time.perf_counter() - t))
    q = mp.Queue()
    p = mp.Process(target=_ab13md_corpus_worker,
                   args=([(M, *_ab13md_structure(bl)) for _, M, bl, _ in probs], q))
    p.start()
    p.join(timeout)
    ab = None
    if p.is_alive():
        p.terminate()
        p.join()
    else:
        ab = q.get()
    print(f"{'kind':>4} {'n':>4} {'mu>0':>5} {'>=0.99mu':>8} {'min lo/mu':>9}"
          f" {'med lo/mu':>9} {'min up/mu':>9} {'max up/mu':>9} {'ms med':>7} {'ms max':>7}"
          f" {'mu=0':>5} {'settled':>7} {'ms med':>7} {'ms max':>7}"
          f" {'ab13md up/mu med':>16} {'max':>7} {'ab ms':>6}")
    for kind in ("rr", "rc", "r1", "all"):
        idx = [i for i, r in enumerate(rows) if kind in ("all", r[0])]
        R = [rows[i] for i in idx]
        pos = [r for r in R if r[1] > 0]
        zero = [r for r in R if r[1] == 0]
        lo = np.array([r[2] / r[1] for r in pos])
        up = np.array([r[3] / r[1] for r in pos])
        t = np.array([r[4] for r in R]) * 1e3
        tz = np.array([r[4] for r in zero]) * 1e3
        settled = sum(r[3] == 0 for r in zero)
        zs = (f"{np.median(tz):7.1f} {tz.max():7.1f}" if len(zero) else f"{'-':>7} {'-':>7}")
        if ab is None:
            why = "slycot missing" if p.exitcode == 0 else "did not finish"
            abs_ = f"{why:>16} {'':>7} {'':>6}"
        else:
            ar = np.array([ab[i][1] / rows[i][1] for i in idx if rows[i][1] > 0])
            am = 1e3 * np.median([ab[i][0] for i in idx])
            abs_ = f"{np.median(ar):16.4f} {ar.max():7.3f} {am:6.2f}"
        print(f"{kind:>4} {len(R):4d} {len(pos):5d} {np.mean(lo >= 0.99):8.3f} {lo.min():9.4f}"
              f" {np.median(lo):9.4f} {up.min():9.6f} {up.max():9.4f} {np.median(t):7.1f}"
              f" {t.max():7.1f} {len(zero):5d} {settled:7d} {zs} {abs_}", flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--corpus", type=int, default=0,
                    help="run the lower-bound corpus of N problems instead (e.g. 1000)")
    ap.add_argument("--elements", type=int, nargs="+", default=[4, 10, 25])
    ap.add_argument("--grid", type=int, default=500,
                    help="points of the log grid 10..1e4 rad/s (the issue's 500-point sweep)")
    ap.add_argument("--nfreq", type=int, nargs="+", default=[500, 50, 10],
                    help="timed points per size (evenly spaced on the grid; the last value "
                         "repeats for further sizes): all 500 at 4 elements, a subset where "
                         "one frequency takes seconds")
    ap.add_argument("--ab13md-freqs", type=int, default=3)
    ap.add_argument("--timeout", type=float, default=120.0)
    ap.add_argument("--lower-elements", type=int, nargs="*", default=[4, 10],
                    help="sizes of the lower-bound table (the old SLSQP-only path takes "
                         "minutes per frequency at 25 elements)")
    ap.add_argument("--lower-only", action="store_true",
                    help="only the lower-bound table (power iteration vs SLSQP only)")
    a = ap.parse_args()
    if a.corpus:
        bench_corpus(a.corpus, a.timeout)
        return
    print(f"{'elem':>4} {'lower old ms':>12} {'lower (power) ms':>16} {'speed-up':>8}"
          f" {'new/old min':>11} {'median':>7} {'max':>7}")
    for n_el in a.lower_elements:
        old, new, r = bench_lower(n_el, 30)
        print(f"{n_el:4d} {1e3 * old:12.1f} {1e3 * new:16.1f} {old / new:7.1f}x"
              f" {r.min():11.4f} {np.median(r):7.4f} {r.max():7.4f}", flush=True)
    if a.lower_only:
        return
    print(f"{'elem':>4} {'size':>5} {'freqs':>5} {'upper ms':>9} {'lower ms':>9} {'both ms':>9}"
          f" {'ab13md ms':>10} {'ab13md/upper':>12} {'ours/ab13md min max':>20}")
    for i, n_el in enumerate(a.elements):
        nf = a.nfreq[min(i, len(a.nfreq) - 1)]
        size, res, idx, ab = bench(n_el, nf, a.ab13md_freqs, a.timeout, a.grid)
        up_ms, lo_ms, both_ms = (1e3 * res[m][0] for m in ("upper", "lower", "both"))
        if ab is None:
            ab_s, ratio, upr = "did not finish", "-", "-"
        else:
            ab_ms = 1e3 * float(np.median([t for t, _ in ab]))
            ours = res["upper"][1][idx, 1]
            ab_s, ratio = f"{ab_ms:10.1f}", f"{ab_ms / up_ms:11.1f}x"
            q = ours / np.array([m for _, m in ab])
            upr = f"{q.min():.5f} {q.max():.5f}"
        print(f"{n_el:4d} {size:5d} {nf:5d} {up_ms:9.1f} {lo_ms:9.1f} {both_ms:9.1f}"
              f" {ab_s:>10} {ratio:>12} {upr:>20}", flush=True)
    up, _, _ = rp_system(4)
    model = sb.assemble(sb.paper_beam())
    K = sb.h2syn(sb.plant(model)).K
    t = time.perf_counter()
    r = sb.robust_performance(up, K, paper_weight())
    print(f"robust_performance sweep, 4 elements: {r.omega.size} frequencies in "
          f"{time.perf_counter() - t:.1f} s; peak mu in [{r.peak_lower:.4g}, "
          f"{r.peak_upper:.4g}] at {r.peak_frequency:.3g} rad/s (whole axis: the paper "
          f"weight's DC gain is 1000)")
    t = time.perf_counter()
    m = sb.robstab(up, K)
    print(f"robstab sweep, 4 elements: {m.omega.size} frequencies in "
          f"{time.perf_counter() - t:.1f} s; peak mu in [{m.peak_lower:.4g}, "
          f"{m.peak_upper:.4g}]")


if __name__ == "__main__":
    main()

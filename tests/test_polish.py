"""The sweeps' polish of per-frequency upper bounds (smartbeam.robust._polish)."""

from __future__ import annotations

import numpy as np
import pytest

from smartbeam.robust._polish import polish
from smartbeam.robust.mu import solve
from smartbeam.systems.blocks import ComplexFull, RealRepeated
from smartbeam.systems.freqresp import freqresp


@pytest.fixture(scope="module")
def loose_sweep():
    """A stable 8-state system with a real repeated block and a full block, and a loose
    certified upper bound (sigma_max, the unstructured bound) at 30 frequencies."""
    rng = np.random.default_rng(7)
    n = 8
    A = rng.standard_normal((n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + 0.2) * np.eye(n)
    B, C = rng.standard_normal((n, 3)), rng.standard_normal((3, n))
    sys = (A, B, C, np.zeros((3, 3)))
    blocks = [RealRepeated(2), ComplexFull(1, 1)]
    w = np.logspace(-1, 1.5, 30)
    G = freqresp(sys, w)
    ups = {float(x): float(np.linalg.norm(G[:, :, k], 2)) for k, x in enumerate(w)}
    tight = {float(x): solve(G[:, :, k], blocks, lower=False, rtol=1e-5).upper
             for k, x in enumerate(w)}
    return sys, blocks, ups, tight


def test_polished_peak_is_the_tight_peak_and_never_above_a_value(loose_sweep):
    """Best first down to the floor (0 here: no known lower bound): the largest value ends
    as a converged full-scaling bound, so the polished peak matches the tight peak of the
    same frequencies (to the polish tolerance), and no value went up."""
    sys, blocks, ups, tight = loose_sweep
    before = dict(ups)
    out = dict(ups)
    counts = polish(sys, blocks, out, rtol=1e-3)
    assert all(out[x] <= before[x] for x in out)
    peak, tight_peak = max(out.values()), max(tight.values())
    assert max(before.values()) > tight_peak * 1.001      # the loose sweep was loose
    assert peak <= tight_peak * (1 + 2e-4)
    assert counts["full"] >= 1


def test_polish_stops_at_the_floor(loose_sweep):
    """With a verified lower bound on the peak (the floor), values within rtol/10 of it are
    left alone: no solve is spent below it."""
    sys, blocks, ups, tight = loose_sweep
    out = dict(ups)
    floor = max(tight.values())
    polish(sys, blocks, out, rtol=1e-3, floor=floor)
    assert max(out.values()) <= floor * (1 + 1e-4) or max(out.values()) <= max(
        tight.values()) * (1 + 2e-4)
    low = dict(ups)
    c = polish(sys, blocks, low, rtol=1e-3, floor=10 * max(ups.values()))
    assert c == {"diag": 0, "full": 0, "recertified": 0, "newton": 0} and low == ups


def test_seeded_polish_resumes_the_sweeps_solves(loose_sweep):
    """Seeds (the sweep's own diagonal solves at some frequencies, as its golden searches
    leave them) are resumed instead of re-solved from a neighbour: fewer Newton steps, and
    the polished values are as tight (every value certified: never below the tight bound)."""
    sys, blocks, ups, tight = loose_sweep
    G = freqresp(sys, np.array(sorted(ups)))
    seeds = {x: solve(G[:, :, k], blocks, lower=False, full=False, rtol=1e-3, max_newton=60)
             for k, x in enumerate(sorted(ups))}
    start = {x: min(ups[x], b.upper) for x, b in seeds.items()}
    plain, seeded = dict(start), dict(start)
    c0 = polish(sys, blocks, plain, rtol=1e-3)
    c1 = polish(sys, blocks, seeded, rtol=1e-3, seeds=seeds)
    assert c1["newton"] < c0["newton"]
    assert max(seeded.values()) <= max(plain.values()) * (1 + 2e-4)
    assert all(seeded[x] >= tight[x] * (1 - 1e-9) and seeded[x] <= start[x] for x in ups)


def test_full_solves_are_centered(loose_sweep, monkeypatch):
    """The polish's full-scaling solves ask for the central point of their target level
    (scalings that re-certify neighbours well) and the diagonal ones do not; on a cluster
    of close frequencies (a golden search's points) the polished values stay certified and
    the peak is the tight one. (Lending a neighbour's full scalings as a warm start shows in
    the stored study summary: the H2 margin's step in tests/data/README.md.)"""
    import smartbeam.robust._polish as P

    sys, blocks, ups, tight = loose_sweep
    x0 = max(tight, key=tight.get)
    xs = x0 * (1 + 1e-3 * np.linspace(-1, 1, 9))
    G = freqresp(sys, xs)
    cluster = {float(x): float(np.linalg.norm(G[:, :, k], 2)) for k, x in enumerate(xs)}
    calls = []
    real = P.mu_solve

    def spy(g, b, **kw):
        w = kw.get("warm_start")
        calls.append((kw["full"], kw["centered"], w is not None and w._state[0].full))
        return real(g, b, **kw)

    monkeypatch.setattr(P, "mu_solve", spy)
    out = dict(cluster)
    counts = polish(sys, blocks, out, rtol=1e-3, chain=False)
    assert counts["full"] >= 1
    assert all(c == f for f, c, _ in calls)
    exact = {x: solve(G[:, :, k], blocks, lower=False, rtol=1e-5).upper
             for k, x in enumerate(cluster)}
    assert all(out[x] >= exact[x] * (1 - 1e-9) for x in out)   # still certified bounds
    assert max(out.values()) <= max(exact.values()) * (1 + 2e-4)

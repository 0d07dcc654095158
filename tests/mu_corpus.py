"""A corpus of small mu problems with exact mu computed independently of the package.

* ``"rr"``: 2x2 complex Gaussian M, two independent real scalars. det(I - M diag(d1, d2)) =
  1 - m11 d1 - m22 d2 + det(M) d1 d2 = 0 gives d2 = (1 - m11 d1) / (m22 - det(M) d1), real
  iff Im[(1 - m11 d1) conj(m22 - det(M) d1)] = 0: a real quadratic in d1. mu = 1 / min over
  its real roots of max(|d1|, |d2|), 0 if it has none.
* ``"rc"``: 2x2 complex Gaussian M, a real scalar d1 and a complex scalar d2. For fixed real
  d1 the smallest complex d2 is |1 - m11 d1| / |m22 - det(M) d1|, so mu = 1 / min over real d1
  of max(|d1|, f(d1)): a dense scan of d1 = tan(theta) plus bounded Brent refinement.
* ``"r1"``: rank-one M = a b^* (n x n, mixed structures), exact by Young / Chen-Fan-Nett
  (``rank_one_mu``, itself checked by brute force in ``test_mu.py``).

``corpus(n)`` returns ``n`` problems (cycling through the three kinds, fixed seed) as
``(kind, M, blocks, exact)``.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

import smartbeam as sb
from smartbeam.robust._mu_closed_form import rank_one_mu
from smartbeam.systems.blocks import as_structure

SEED = 20240914


def crandn(rng, *shape):
    return rng.standard_normal(shape) + 1j * rng.standard_normal(shape)


def exact_rr(M):
    """Exact mu of a 2x2 complex M with two independent real scalars (0 if none)."""
    m11, m22, d = M[0, 0], M[1, 1], M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    # Im[(1 - m11 x)(conj m22 - conj d x)] = c0 + c1 x + c2 x^2
    c0 = np.imag(np.conj(m22))
    c1 = np.imag(-np.conj(d) - m11 * np.conj(m22))
    c2 = np.imag(m11 * np.conj(d))
    best = np.inf
    for x in np.roots([c2, c1, c0]):
        if abs(x.imag) > 1e-9 * max(1.0, abs(x)):
            continue
        x = x.real
        den = m22 - d * x
        if abs(den) < 1e-14:
            continue
        y = (1 - m11 * x) / den
        # the quadratic makes y real; check it on det itself
        Delta = np.diag([x, y.real])
        if abs(np.linalg.det(np.eye(2) - M @ Delta)) > 1e-8 * (1 + abs(x) + abs(y)) ** 2:
            continue
        best = min(best, max(abs(x), abs(y.real)))
    return 0.0 if not np.isfinite(best) else 1.0 / best


def exact_rc(M, n_grid=20001):
    """Exact mu of a 2x2 complex M with a real scalar d1 and a complex scalar d2."""
    m11, m22, d = M[0, 0], M[1, 1], M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]

    def g(x):       # max(|d1|, |d2|) at the smallest complex d2 for this real d1
        den = abs(m22 - d * x)
        f = np.inf if den == 0 else abs(1 - m11 * x) / den
        return max(abs(x), f)

    th = np.linspace(-np.pi / 2, np.pi / 2, n_grid)[1:-1]
    xs = np.tan(th)
    vals = np.array([g(x) for x in xs])
    best = float(vals.min())
    for i in np.argsort(vals)[:6]:                 # refine the best few grid minima
        lo, hi = xs[max(i - 1, 0)], xs[min(i + 1, len(xs) - 1)]
        r = minimize_scalar(g, bounds=(lo, hi), method="bounded",
                            options={"xatol": 1e-14 * max(1.0, abs(xs[i]))})
        best = min(best, float(r.fun))
    return 1.0 / best


RANK_ONE_STRUCTURES = [
    [sb.RealRepeated(1), sb.RealRepeated(1), sb.RealRepeated(1)],
    [sb.RealRepeated(1), sb.ComplexRepeated(1), sb.RealRepeated(1)],
    [sb.RealRepeated(2), sb.ComplexFull(1, 1), sb.RealRepeated(1)],
    [sb.RealRepeated(1), sb.RealRepeated(1), sb.ComplexFull(2, 2)],
]


def corpus(n, seed=SEED):
    """``n`` problems (kind, M, blocks, exact), kinds cycling rr, rc, rr, r1, ..."""
    rng = np.random.default_rng(seed)
    out = []
    kinds = ["rr", "rc", "rr", "r1"]
    for i in range(n):
        kind = kinds[i % len(kinds)]
        if kind == "rr":
            M = crandn(rng, 2, 2)
            blocks = [sb.RealRepeated(1), sb.RealRepeated(1)]
            exact = exact_rr(M)
        elif kind == "rc":
            M = crandn(rng, 2, 2)
            blocks = [sb.RealRepeated(1), sb.ComplexRepeated(1)]
            exact = exact_rc(M)
        else:
            blocks = RANK_ONE_STRUCTURES[(i // 4) % len(RANK_ONE_STRUCTURES)]
            s = as_structure(blocks)
            m, nn = s.m_shape
            a, b = crandn(rng, m), crandn(rng, nn)
            M = np.outer(a, b.conj())
            exact = rank_one_mu(a, b, s)
        out.append((kind, M, blocks, float(exact)))
    return out

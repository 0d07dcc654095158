r"""Exact mu for structures where it has a closed form (Packard & Doyle 1993; Young 1994).

* one full complex block: :math:`\mu = \bar\sigma(M)`;
* one repeated complex scalar: :math:`\mu = \rho(M)`;
* one repeated real scalar: :math:`\mu = \max |\lambda|` over the real eigenvalues (0 if none);
* rank-one :math:`M = a b^*`, any structure (Young 1994; Chen, Fan & Nett 1994):
  :math:`\mu = \min_\theta \sum_{\text{real}} |\operatorname{Re} z_i + \theta
  \operatorname{Im} z_i| + \sqrt{1+\theta^2}\,\big(\sum_{\text{complex}} |z_i| +
  \sum_{\text{full}} \|a_i\|\|b_i\|\big)` with :math:`z_i = b_i^* a_i`.

The single-block functions return ``(mu, perturbation or None, T, Gh)`` where ``T``, ``Gh``
give the upper-bound certificate :math:`D = T^*T`, :math:`G = T^*\hat G T` (or ``None`` when
the eigenvector matrix is too ill-conditioned to certify the closed form; the general
algorithm is used then).
"""

from __future__ import annotations

import numpy as np

from ..systems.blocks import ComplexFull, RealRepeated, Structure
from ._svd import norm2, svd

__all__ = ["full_block", "complex_repeated", "real_repeated", "rank_one_mu"]

_COND_MAX = 1e8


def full_block(M: np.ndarray):
    U, s, Vh = svd(M)
    if s[0] == 0:
        return 0.0, None, np.eye(M.shape[1], dtype=complex), None
    delta = np.outer(Vh[0].conj(), U[:, 0].conj()) / s[0]
    return float(s[0]), delta, None, None


def _eig_basis(M: np.ndarray):
    lam, V = np.linalg.eig(M)
    if np.linalg.cond(V) > _COND_MAX:
        return lam, None
    return lam, np.linalg.inv(V)


def complex_repeated(M: np.ndarray):
    lam, T = _eig_basis(M)
    i = int(np.argmax(np.abs(lam)))
    rho = float(abs(lam[i]))
    delta = np.eye(M.shape[0]) / lam[i] if rho > 0 else None
    return rho, delta, T, None


def real_repeated(M: np.ndarray, real_tol: float = 1e-9):
    """Largest |real eigenvalue|; ``real_tol`` (relative to sigma_max) decides realness."""
    lam, T = _eig_basis(M)
    smax = norm2(M)
    is_real = np.abs(lam.imag) <= real_tol * max(smax, 1e-300)
    mu = float(np.max(np.abs(lam.real[is_real]))) if is_real.any() else 0.0
    delta = None
    if mu > 0:
        i = int(np.argmax(np.where(is_real, np.abs(lam.real), -1.0)))
        delta = np.eye(M.shape[0]) / lam[i].real
    if T is None:
        return mu, delta, None, None
    # In the eigenbasis Mh = diag(lam) and H_ii = |lam_i|^2 - 2 g_i Im(lam_i): choose g_i to
    # put every non-real eigenvalue at a target below mu^2 (strictly negative if mu = 0).
    target = 0.5 * mu**2 if mu > 0 else -(smax**2)
    g = np.zeros(len(lam))
    nr = ~is_real
    g[nr] = (np.abs(lam[nr]) ** 2 - target) / (2 * lam[nr].imag)
    return mu, delta, T, np.diag(g).astype(complex)


def rank_one_mu(a, b, structure: Structure) -> float:
    """Exact mu of ``M = a b^*`` for any block structure (``a`` has M's rows, ``b`` its columns).

    Examples
    --------
    >>> import numpy as np
    >>> from smartbeam.systems.blocks import as_structure, RealRepeated
    >>> s = as_structure([RealRepeated(1), RealRepeated(1)])
    >>> round(rank_one_mu(np.array([1, 1j]), np.array([1, 1]), s), 6)  # z = (1, 1j)
    1.0
    """
    a = np.asarray(a, dtype=complex).ravel()
    b = np.asarray(b, dtype=complex).ravel()
    zr, radius = [], 0.0
    for blk, rs, cs in zip(structure.blocks, structure.row_slices, structure.col_slices,
                           strict=True):
        ai, bi = a[cs], b[rs]
        if isinstance(blk, ComplexFull):
            radius += float(np.linalg.norm(ai) * np.linalg.norm(bi))
        elif isinstance(blk, RealRepeated):
            zr.append(complex(np.vdot(bi, ai)))
        else:
            radius += abs(complex(np.vdot(bi, ai)))
    zr = np.array(zr, dtype=complex)

    def f(th):
        return float(np.sum(np.abs(zr.real + th * zr.imag)) + radius * np.hypot(1.0, th))

    im = zr.imag
    nz = np.abs(im) > 0
    breaks = np.sort(-zr.real[nz] / im[nz]) if nz.any() else np.array([])
    cands = list(breaks) + [0.0]
    edges = [-np.inf, *breaks, np.inf]
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        if np.isfinite(lo) and np.isfinite(hi):
            mid = 0.5 * (lo + hi)
        else:
            mid = hi - 1.0 if np.isfinite(hi) else lo + 1.0 if np.isfinite(lo) else 0.0
        c1 = float(np.sum(np.sign(zr.real + mid * im) * im))   # slope of the linear part
        if radius > abs(c1):
            th = -c1 / np.sqrt(radius**2 - c1**2)
            if lo <= th <= hi:
                cands.append(th)
    return min(f(th) for th in cands)

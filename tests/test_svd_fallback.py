"""The SVD helper falls back to LAPACK gesvd when NumPy's gesdd reports non-convergence
(seen on a finite 172 x 172 robust-performance matrix of the 25-element beam)."""

import numpy as np
from numpy.testing import assert_allclose

from smartbeam.robust import _svd


def _failing_gesdd(monkeypatch):
    real = np.linalg.svd

    def svd(a, *args, **kw):
        if np.asarray(a).shape[-1] == 5:
            raise np.linalg.LinAlgError("SVD did not converge")
        return real(a, *args, **kw)

    monkeypatch.setattr(_svd.np.linalg, "svd", svd)
    return real


def test_fallback_matrix_and_stack(monkeypatch):
    rng = np.random.default_rng(0)
    A = rng.standard_normal((3, 4, 5)) + 1j * rng.standard_normal((3, 4, 5))
    ref = np.linalg.svd(A, compute_uv=False)
    real = _failing_gesdd(monkeypatch)
    assert_allclose(_svd.svd(A, compute_uv=False), ref, rtol=1e-12)
    U, s, Vh = _svd.svd(A[0])
    assert_allclose((U[:, :4] * s) @ Vh[:4], A[0], atol=1e-12)
    U, s, Vh = _svd.svd(A)
    assert U.shape == (3, 4, 4) and s.shape == (3, 4) and Vh.shape == (3, 5, 5)
    assert_allclose(np.einsum("fij,fj,fjk->fik", U, s, Vh[:, :4]), A, atol=1e-12)
    assert_allclose(_svd.norm2(A[1]), real(A[1], compute_uv=False)[0], rtol=1e-12)
    assert _svd.norm2(np.zeros((0, 3))) == 0.0

"""Regularization of singular H-infinity problems (internal).

A rank-deficient D12 (the controls are not all penalized) is made regular by appending
``eps * u`` to z; a rank-deficient D21 (noise-free measurements) by a new disturbance input
entering y as ``eps * I``. Both only enlarge the closed-loop map (rows / columns are added),
so a controller certified for the regularized plant at level gamma achieves at most gamma on
the plant as given; the certificate is nevertheless recomputed on the plant as given.

The default eps is ``1e-4`` times a gain scale of the channel: for P12 the larger of
||D12|| and ||C1|| ||B2|| / ||A|| (a high-frequency gain estimate), for P21 the same with
D21, C2, B1.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from . import _normalize as norm_

__all__ = ["regularize_parts", "DEFAULT_RELATIVE_EPS"]

DEFAULT_RELATIVE_EPS = 1e-4


def _scale(D, C, B, A):
    n2 = lambda M: float(np.linalg.norm(M, 2)) if M.size else 0.0  # noqa: E731
    s = max(n2(D), n2(C) * n2(B) / max(n2(A), 1e-300))
    return s if s > 0 else 1.0


def regularize_parts(p: norm_.Parts, report, regularize):
    """(plant, {"D12": eps, "D21": eps}) with the needed regularization applied."""
    if regularize is False or regularize is None:
        return p, {}

    if not isinstance(regularize, bool) and not (
            isinstance(regularize, int | float) and regularize > 0):
        raise ConfigError("regularize", regularize, "must be True, False or an eps > 0")
    added = {}
    n, nw, nu, nzz, ny = p.sizes()
    if not report["D12 rank"].passed:
        eps = (DEFAULT_RELATIVE_EPS * _scale(p.D12, p.C1, p.B2, p.A)
               if regularize is True else float(regularize))
        p = norm_.Parts(p.A, p.B1, p.B2, np.vstack([p.C1, np.zeros((nu, n))]), p.C2,
                     np.vstack([p.D11, np.zeros((nu, nw))]),
                     np.vstack([p.D12, eps * np.eye(nu)]), p.D21, p.D22)
        added["D12"] = eps
    if not report["D21 rank"].passed:
        eps = (DEFAULT_RELATIVE_EPS * _scale(p.D21, p.C2, p.B1, p.A)
               if regularize is True else float(regularize))
        nzz = p.C1.shape[0]
        p = norm_.Parts(p.A, np.hstack([p.B1, np.zeros((n, ny))]), p.B2, p.C1, p.C2,
                     np.hstack([p.D11, np.zeros((nzz, ny))]), p.D12,
                     np.hstack([p.D21, eps * np.eye(ny)]), p.D22)
        added["D21"] = eps
    return p, added

"""What decides the rounding of a run: library versions, BLAS kernels and numpy's SIMD loops.

Two runs of the same code give bit-identical numbers when this fingerprint is the same (the
library fixes the BLAS thread count, :mod:`smartbeam._threads`). Across machines it is not:
OpenBLAS picks its kernels by CPU (``DYNAMIC_ARCH``) and numpy dispatches its ufunc loops
(``sin``, ``exp``, reductions) to the widest SIMD extension the CPU has (AVX2 on one, AVX-512
on another), so the last bits of a sum or of a transcendental function differ, and the
differences propagate by each quantity's conditioning. The study's provenance records the
fingerprint, so that a comparison of two summaries knows whether to expect identical bits.
"""

from __future__ import annotations

import platform

__all__ = ["numerics_fingerprint"]


def _simd() -> str:
    """numpy's baseline and the dispatch targets this CPU enables, e.g. ``X86_V2+X86_V3``."""
    try:
        from numpy._core import _multiarray_umath as um
    except ImportError:  # pragma: no cover - numpy < 2
        from numpy.core import _multiarray_umath as um
    feats = getattr(um, "__cpu_features__", {})
    enabled = [t for t in getattr(um, "__cpu_dispatch__", []) if feats.get(t)]
    return "+".join(list(getattr(um, "__cpu_baseline__", [])) + enabled) or "unknown"


def _blas() -> str:
    """numpy's and scipy's BLAS libraries, with version and kernel architecture (others
    that an import loaded, e.g. slycot's own, do not enter; where numpy's and scipy's
    cannot be told apart from them, every loaded BLAS is listed)."""
    import os

    from threadpoolctl import threadpool_info

    infos = [i for i in threadpool_info() if i.get("user_api") == "blas"]
    ours = [i for i in infos if os.path.basename(os.path.dirname(i.get("filepath", "")))
            .split(".")[0] in ("numpy", "scipy")]
    libs = sorted({f"{i.get('internal_api')} {i.get('version')} {i.get('architecture')}"
                   for i in (ours or infos)})
    return ", ".join(libs) or "none loaded"


def numerics_fingerprint() -> str:
    """One line naming what decides the rounding in this process.

    Examples
    --------
    >>> from smartbeam._numerics import numerics_fingerprint
    >>> "numpy" in numerics_fingerprint() and "simd" in numerics_fingerprint()
    True
    """
    import numpy as np
    import scipy
    import scipy.linalg  # noqa: F401 - loads scipy's BLAS, so that it is listed

    return (f"python {platform.python_version()}; numpy {np.__version__}; "
            f"scipy {scipy.__version__}; simd {_simd()}; blas {_blas()}")

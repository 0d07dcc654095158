"""Assembly of a :class:`~smartbeam.SmartBeam` into a :class:`~smartbeam.StructuralModel`.

Global DOF ordering: node i (from the root, x = 0) carries DOFs ``2 i`` (transverse
displacement w, positive up) and ``2 i + 1`` (section rotation theta, positive
counter-clockwise, theta = dw/dx for Euler-Bernoulli). Constrained DOFs are removed; the model's
matrices act on the remaining *free* DOFs in the same order.

Matrices are dense ``numpy`` arrays up to :data:`DENSE_LIMIT` free DOFs and
``scipy.sparse.csr_array`` above (banded: a 2,000-element beam has 4,000 DOFs).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sps

from .._threads import with_blas_threads
from ..errors import ConfigError
from .damping import damping_matrix
from .elements import element_matrices
from .model import StructuralModel
from .section import Section, section
from .spec import SmartBeam

__all__ = ["assemble", "mesh", "DENSE_LIMIT"]

DENSE_LIMIT = 600


def mesh(spec: SmartBeam) -> tuple[np.ndarray, np.ndarray]:
    """Node coordinates and, per element, the index of the patch over it (-1 for none).

    ``n_elements`` uniform elements, refined so that every patch end is a node (a patch end
    within 1e-9 L of a uniform node is snapped to it). Beams that are not clamped-free also get
    a node at midspan, which is where their "tip" response is read.
    """
    L = spec.length
    x = [np.linspace(0.0, L, spec.n_elements + 1)]
    x += [np.array([p.start, p.end]) for p in spec.patches]
    if spec.boundary != "clamped-free":
        x.append(np.array([0.5 * L]))
    x = np.sort(np.concatenate(x))
    keep = np.concatenate([[True], np.diff(x) > 1e-9 * L])
    x = x[keep]
    x[-1] = L
    mid = 0.5 * (x[:-1] + x[1:])
    owner = np.full(mid.size, -1, dtype=int)
    for j, p in enumerate(spec.patches):
        owner[(mid > p.start) & (mid < p.end)] = j
    return x, owner


def _constrained_dofs(spec: SmartBeam, n_nodes: int) -> list[int]:
    last = n_nodes - 1
    if spec.boundary == "clamped-free":
        return [0, 1]
    if spec.boundary == "simply-supported":
        return [0, 2 * last]
    return [0, 1, 2 * last, 2 * last + 1]  # clamped-clamped


def _element_sections(spec: SmartBeam, owner: np.ndarray) -> list[Section]:
    host = section(spec)
    laminates = [section(spec, p) for p in spec.patches]
    return [host if j < 0 else laminates[j] for j in owner]


def _global_matrices(spec, x, sections):
    n_dof = 2 * x.size
    timo = spec.theory == "timoshenko"
    cache: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
    rows, cols, kval, mval = [], [], [], []
    for e, s in enumerate(sections):
        le = float(x[e + 1] - x[e])
        rhoI = s.rhoI if (timo or spec.rotary_inertia) else 0.0
        key = (round(le, 15), s.EI, s.rhoA, rhoI, s.kGA if timo else None)
        if key not in cache:
            cache[key] = element_matrices(le, s.EI, s.rhoA, rhoI, s.kGA if timo else None)
        ke, me = cache[key]
        dofs = np.arange(2 * e, 2 * e + 4)
        rows.append(np.repeat(dofs, 4))
        cols.append(np.tile(dofs, 4))
        kval.append(ke.ravel())
        mval.append(me.ravel())
    idx = (np.concatenate(rows), np.concatenate(cols))
    K = sps.coo_array((np.concatenate(kval), idx), shape=(n_dof, n_dof)).tocsr()
    M = sps.coo_array((np.concatenate(mval), idx), shape=(n_dof, n_dof)).tocsr()
    if spec.tip_mass or spec.tip_inertia:
        # point mass (and its rotary inertia) on the tip node, x = L (clamped-free only)
        tip = np.array([n_dof - 2, n_dof - 1])
        M = M + sps.coo_array((np.array([float(spec.tip_mass), float(spec.tip_inertia)]),
                               (tip, tip)), shape=(n_dof, n_dof)).tocsr()
    return K, M


def _piezo_matrices(spec, x):
    """Actuator moments per volt (n_dof x n_patches), sensor charge per DOF (n_patches x n_dof)."""
    n_dof = 2 * x.size
    B = np.zeros((n_dof, spec.n_patches))
    C = np.zeros((spec.n_patches, n_dof))
    for j, p in enumerate(spec.patches):
        s = section(spec, p)
        a = int(np.argmin(np.abs(x - p.start)))
        b = int(np.argmin(np.abs(x - p.end)))
        B[2 * b + 1, j] += s.actuator_moment_per_volt
        B[2 * a + 1, j] -= s.actuator_moment_per_volt
        C[j, 2 * b + 1] += s.sensor_charge_per_rad
        C[j, 2 * a + 1] -= s.sensor_charge_per_rad
    return B, C


@with_blas_threads
def assemble(spec: SmartBeam) -> StructuralModel:
    """Finite-element model of ``spec``: free-DOF M, D, K and the piezo maps.

    Examples
    --------
    >>> import smartbeam as sb
    >>> model = sb.assemble(sb.paper_beam(n_elements=4))
    >>> model.shape, model.actuator_matrix.shape
    ((8, 8), (8, 4))
    >>> [round(float(f), 2) for f in model.natural_frequencies(3)]
    [3.31, 20.78, 58.56]
    """
    if not isinstance(spec, SmartBeam):
        raise ConfigError("spec", type(spec).__name__, "must be a SmartBeam")
    x, owner = mesh(spec)
    K, M = _global_matrices(spec, x, _element_sections(spec, owner))
    B, C = _piezo_matrices(spec, x)
    fixed = _constrained_dofs(spec, x.size)
    free = np.setdiff1d(np.arange(2 * x.size), fixed)
    K = K[free][:, free]
    M = M[free][:, free]
    if free.size <= DENSE_LIMIT:
        K, M = K.toarray(), M.toarray()
        K, M = 0.5 * (K + K.T), 0.5 * (M + M.T)
    D = damping_matrix(spec.damping, M, K)
    labels = tuple((int(i // 2), "w" if i % 2 == 0 else "theta") for i in free)
    return StructuralModel(
        spec=spec, M=M, K=K, D=D, nodes=x, free_dofs=free, dof_labels=labels,
        actuator_matrix=B[free], sensor_charge_matrix=C[:, free],
    )
